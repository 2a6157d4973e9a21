# Tactile readings of the gripper's finger pads at one instant.

std_msgs/Header header
FingerContact[] fingers
