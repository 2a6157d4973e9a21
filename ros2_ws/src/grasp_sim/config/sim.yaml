# Defaults of sim_node's parameters. The node declares exactly these; override them with
# `--ros-args -p name:=value` or a file of your own passed with `--params-file`.
/**:
  ros__parameters:
    # Task to serve: reach, push, slide or pick_and_place.
    task: reach
    # sparse: -(d > 0.05 m); dense: -d, d the goal distance in metres.
    reward_type: sparse
    # What the task's normalised actions move: ee (end-effector displacement) or joints.
    control_mode: ee
    # lockstep: each command is one control step, answered by one observation.
    # free_running: step at the control rate (25 Hz) with the latest command, like a robot.
    mode: lockstep
    # lockstep only: poll this long (seconds) for the next command before sleeping; the next
    # command usually follows within a millisecond. 0 never polls (many sim nodes per core).
    lockstep_poll: 0.002
    # free_running only: hold position when no command arrived for this long, seconds.
    command_timeout: 0.5
    # Seed of the episode the node starts in (later episodes are seeded by reset requests).
    seed: 0
    # Publication rates in Hz of simulated time (at most the 25 Hz control rate; 0 = off).
    joint_state_rate: 25.0
    pose_rate: 25.0
    tactile_rate: 25.0
    # RGB-D camera: rate (0 = off), resolution in pixels, vertical field of view in degrees,
    # eye and target points in the robot base frame panda_link0 (metres), frame of the images
    # (the optical frame, placed in the base frame on /tf_static where tf2 is installed).
    camera_rate: 0.0
    camera_width: 128
    camera_height: 128
    camera_fov: 60.0
    camera_eye: [1.5, 0.0, 0.6]
    camera_target: [0.6, 0.0, 0.1]
    camera_frame_id: camera_color_optical_frame
