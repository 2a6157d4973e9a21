# A command to the arm, from the learner (or any controller) to the simulator or robot driver.
#
# In lockstep mode every command advances the environment by exactly one control step and is
# answered by one GoalObservation carrying the same `seq`. In free-running mode the latest
# command is applied at the control rate until a newer one arrives.

# Control modes.
# Normalised end-effector displacement along x, y, z of the base frame in [-1, 1]
# (scaled by the task's maximum displacement per step), plus one gripper value in [-1, 1]
# when the task's gripper is not blocked.
uint8 MODE_CARTESIAN_DELTA = 0

std_msgs/Header header
# Sender's sequence number, strictly increasing; echoed back in GoalObservation.command_seq.
uint64 seq
uint8 mode
# Length must equal the task's action dimension (see TaskSpec.action_dim).
float64[] values
