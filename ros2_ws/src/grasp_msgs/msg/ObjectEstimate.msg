# The object's position as a perception node (grasp_perception) estimates it, from the camera
# frame of header.stamp and the hand, in header.frame_id (panda_link0).

std_msgs/Header header
# Whether the object was found. Without it, position and covariance are NaN and `reason` says
# why: an object out of view or hidden is reported as such, never by repeating an older estimate.
bool seen
# The object's centre, m.
geometry_msgs/Point position
# Row-major 3x3 covariance of the position, m^2.
float64[9] covariance
# Seconds from the frame's stamp to this estimate's publication, on the node's clock.
float64 age
# Pixels of the object in the frame.
uint32 pixels
# What placed it: "camera", "hand" (held and hidden from the camera), "camera+hand"; empty when
# not seen.
string source
# Why it was not seen; empty when it was.
string reason
