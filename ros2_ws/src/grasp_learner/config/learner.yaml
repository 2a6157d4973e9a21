# Defaults of the `train` node's own parameters. Hyperparameters come from the preset named here
# (config/presets.yaml) and can each be overridden as a parameter of the same name, e.g.
#   ros2 run grasp_learner train --ros-args -p preset:=reach -p batch_size:=128
/**:
  ros__parameters:
    # Hyperparameter preset from presets.yaml.
    preset: reach
    # Namespaces of the environments to drive, one sim node (or robot driver) each.
    # [""] is a single environment in the learner's own namespace.
    env_namespaces: [""]
    # How long to wait for the environments' services at start-up, in seconds.
    # range: 0.0..
    connect_timeout: 30.0
    # How long to wait for one step's observation before declaring an environment dead, seconds.
    # range: 0.0..
    step_timeout: 10.0
    # An environment that stops answering (its sim node died or hangs) costs the episode it was
    # in: the others step on, and the next reset waits this long (seconds) for it to come back
    # under its namespace (./grasp train restarts a sim node that exits) before the run stops.
    # 0 stops the run at the first failure. Data-parallel learners always stop.
    # range: 0.0..
    recover_timeout: 120.0
    # Poll this long (seconds) for each step's observation before sleeping: an answer due
    # within a millisecond then costs no thread wake-up. 0 never polls. Polling takes the CPU
    # and the interpreter lock from the update thread of overlap_updates (Push, 2 sim nodes:
    # 201 env steps/s polling 2 ms, 221 not), and gains nothing measurable without it
    # (163 and 165), so it is off by default.
    # range: 0.0..
    lockstep_poll: 0.0
    # Where the object's state in the observations comes from: ground_truth (the environment's
    # observations as they come) or camera (each environment's perception node, from the camera
    # frame of the same step: `ros2 run grasp_perception perception_node` in its namespace,
    # beside a sim node with -p camera_rate:=25.0). The success the sim judges stays ground
    # truth; grasp_learner.object_source says what replaces what.
    object_source: ground_truth
    # Seconds to wait for a step's object estimate once its observation arrived (object_source
    # camera); a frame without one counts as not seeing the object.
    # range: 0.0..
    estimate_timeout: 1.0
    # Recorders (`ros2 run grasp_bag record`) to wait for, up to connect_timeout, before the
    # first episode, so that none goes unrecorded; ./grasp train --record sets 1. 0 starts at
    # once.
    # range: 0..
    recorders: 0
    # Run directory to continue from its checkpoint ("" starts a new run); same as --resume.
    resume: ""
    # Where each run writes its config, progress log and policy; a new subfolder per run.
    runs_dir: runs
    # Recorded bags (directories or .mcap files) whose complete episodes of the task fill the
    # replay buffer before training ([""] = none; same as `train --bags PATH ...`).
    bags: [""]
    # Demonstration bags (directories or .mcap files) whose complete episodes of the task are kept
    # in a demonstration buffer of their own: every update samples demo_batch_size transitions
    # from it and behaviour-clones them (Nair et al. 2018; bc_weight, q_filter). ([""] = none;
    # same as `train --demos PATH ...`.)
    demos: [""]
    # Gradient updates to run on the recorded episodes before the first rollout (only with bags).
    # range: 0..
    pretrain_updates: 1000
    # Data-parallel learners (torch.distributed, gloo): how many learner processes average
    # their gradients. Each learner drives its own env_namespaces.
    # range: 1..
    world_size: 1
    # This learner's rank among the data-parallel learners, below world_size (0 writes the
    # run's logs and agent).
    # range: 0..
    rank: 0
    # Address rank 0 of the data-parallel learners listens on. Keep it on 127.0.0.1 unless the
    # learners run on several hosts.
    master_addr: "127.0.0.1"
    # TCP port rank 0 of the data-parallel learners listens on.
    # range: 1..65535
    master_port: 29500
