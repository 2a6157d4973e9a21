# Tolerance of a grasp's final width, as in franka_gripper: the grasp succeeds when
# width - inner <= final width <= width + outer. Metres.
float64 inner
float64 outer
