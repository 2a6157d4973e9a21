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
    connect_timeout: 30.0
    # How long to wait for one step's observation before declaring an environment dead, seconds.
    step_timeout: 10.0
    # Poll this long (seconds) for each step's observation before sleeping: an answer due
    # within a millisecond then costs no thread wake-up. 0 never polls. Polling takes the CPU
    # and the interpreter lock from the update thread of overlap_updates (Push, 2 sim nodes:
    # 201 env steps/s polling 2 ms, 221 not), and gains nothing measurable without it
    # (163 and 165), so it is off by default.
    lockstep_poll: 0.0
    # Run directory to continue from its checkpoint ("" starts a new run); same as --resume.
    resume: ""
    # Where each run writes its config, progress log and policy; a new subfolder per run.
    runs_dir: runs
    # Recorded bags (directories or .mcap files) whose complete episodes of the task fill the
    # replay buffer before training ([""] = none; same as `train --bags PATH ...`), and how
    # many gradient updates to run on them before the first rollout (only with bags).
    bags: [""]
    pretrain_updates: 1000
    # Data-parallel learners (torch.distributed, gloo): how many learner processes average
    # their gradients, this one's rank (0 writes the run's logs), and where rank 0 listens.
    # Each learner drives its own env_namespaces. Keep master_addr on 127.0.0.1 unless the
    # learners run on several hosts.
    world_size: 1
    rank: 0
    master_addr: "127.0.0.1"
    master_port: 29500
