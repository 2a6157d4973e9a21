# Defaults of sim_node's parameters. The node declares exactly these; override them with
# `--ros-args -p name:=value` or a file of your own passed with `--params-file`.
/**:
  ros__parameters:
    # Task to serve: reach (push, slide and pick_and_place follow).
    task: reach
    # sparse: -(d > 0.05 m); dense: -d, d the goal distance in metres.
    reward_type: sparse
    # Seed of the episode the node starts in (later episodes are seeded by reset requests).
    seed: 0
    # Frame of the positions in observations: the robot base frame (REP-103: x forward, y left,
    # z up, metres).
    frame_id: panda_link0
