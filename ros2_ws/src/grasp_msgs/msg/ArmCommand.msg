# A command to the arm, from the learner (or any controller) to the simulator or robot driver.
#
# In lockstep mode every command advances the environment by exactly one control step and is
# answered by one GoalObservation carrying the same `seq`. In free-running mode the latest
# command is applied at the control rate until a newer one arrives.

# Control modes.
# The task's normalised action, TaskSpec.action_dim values, each in [action_low, action_high]
# (commands outside are refused, not clipped). With
# TaskSpec.control_mode "ee": end-effector displacement along x, y, z of the base frame (times
# the task's maximum displacement per step, 5 cm), plus a gripper value when the task's gripper
# is not blocked. With "joints": the 7 arm joints' displacements (times 0.05 rad), plus gripper.
uint8 MODE_ACTION = 0
# Absolute joint position targets: 7 arm joint angles in radians, optionally followed by the
# finger opening width in metres (8 values), within the joint limits and [0, 0.08] m.
uint8 MODE_JOINT_POSITION = 1

std_msgs/Header header
# The session the command belongs to: the token the environment's Reset answered with. An
# environment serves one session at a time; a command of any other is rejected (counted and
# logged, never stepped, never answered), so that nothing but the controller that reset it drives
# the robot.
uint64 session
# The episode the command is for: GoalObservation.episode of the observation its Reset answered
# with. A command of an earlier episode (one sent before a reset and delivered after it, as a
# node that was stalled delivers its backlog) is dropped: counted, never stepped, never answered.
uint64 episode
# Sender's sequence number, strictly increasing; echoed back in GoalObservation.command_seq.
uint64 seq
uint8 mode
# Length: TaskSpec.action_dim for MODE_ACTION; 7 or 8 for MODE_JOINT_POSITION.
float64[] values
