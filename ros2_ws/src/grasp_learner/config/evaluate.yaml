# Defaults of the `evaluate` node's own parameters. The environment connection (env_namespaces,
# connect_timeout, step_timeout, lockstep_poll) is set as for `train`, in learner.yaml, e.g.
#   ros2 run grasp_learner evaluate RUN_DIR --ros-args -p episodes:=20 -p seed:=123
/**:
  ros__parameters:
    # Deterministic episodes to run, spread over the environments.
    # range: 1..
    episodes: 20
    # Seed of the episodes' reset seeds (and of the policy's random stream).
    # range: 0..
    seed: 0
    # The actor's weights to act with: "run" (those the run's averaged_policy chose), "latest"
    # (the weights of its last update) or "averaged" (its target actor, the Polyak average of
    # its recent weights).
    policy: run
    # Where the object's state in the observations comes from: "run" (the source the run learnt
    # from), "ground_truth" or "camera" (each environment's perception node; learner.yaml says
    # more). A policy of either source acts on the other: trained on ground truth and evaluated
    # on the camera is the HER paper's real-robot experiment.
    object_source: run
    # PNG file for a strip of the first episode's camera frames ("" records none); the sim node
    # must publish its camera (-p camera_rate:=25.0).
    frames_png: ""
    # Keep every frame_every-th camera frame in the strip.
    # range: 1..
    frame_every: 4
    # Seconds to wait for the camera before giving up (at start, and for the first frame).
    # range: 0.0..
    camera_timeout: 5.0
