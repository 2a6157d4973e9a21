# What a learner needs to know about a task, so that no dimension is hard-coded.

string task
# "sparse" (-(d > distance_threshold)) or "dense" (-d), d the goal distance in metres; minus
# damage_penalty on every damaged step where something can be damaged. "sparse_grip_limit" and
# "dense_grip_limit" (the soft task with grip_goal): the goal's last component is the largest
# grip allowed, as a share of what damages the object (1.0 for the task as posed), the achieved
# goal's the episode's peak grip so far; a grip beyond the limit costs the damage penalty and
# fails the goal, d is the distance of the position alone (grasp_interface.rewards).
string reward_type
uint32 observation_dim
uint32 goal_dim
uint32 action_dim
# What MODE_ACTION commands move: "ee" (end-effector displacement) or "joints".
string control_mode
float64 action_low
float64 action_high
# Success radius in metres.
float64 distance_threshold
uint32 max_episode_steps
# Control period in seconds.
float64 control_dt
# Frame of achieved_goal and desired_goal (positions): "panda_link0", the robot base frame.
string goal_frame_id
# Reward subtracted on every step after a soft object was damaged (0: nothing can be damaged);
# success needs the goal reached and no damage. See grasp_interface.rewards.
float64 damage_penalty
# Where an arm action component of 1 puts the arm's target: metres of end-effector displacement
# ("ee") or radians of one joint ("joints") ahead of where the arm is.
float64 arm_action_scale
# Metres of finger-width target change for a gripper action component of 1.
float64 finger_action_scale
# What the gripper action component does: "none" (no component: the fingers are held shut),
# "width" (it changes the finger width target by finger_action_scale metres per unit, the
# fingers pushing with the hand's full force) or "force_band" (the open/closed hand of
# grasp_interface.grip_band, squeezing within grip_band).
string gripper
# [low, high] finger forces in N between which the object is held and not harmed (a soft
# object's band: the squeeze of a "force_band" gripper); empty where any grip will do.
float64[] grip_band

# Layout of the observation vector: entry i spans [observation_starts[i], observation_stops[i])
# and is named observation_names[i], in observation_units[i]. observation_frames[i] is the frame
# a position is measured from ("panda_link0"), empty for what has no origin (velocities, angles,
# widths); every vector is along the base frame's axes.
string[] observation_names
uint32[] observation_starts
uint32[] observation_stops
string[] observation_units
string[] observation_frames
