# Published by the simulator when an episode ends.

std_msgs/Header header
uint64 episode
uint32 steps
float64 episode_return
bool is_success
# Seed the episode was reset with; -1 when the generator simply continued.
int64 seed
# Wall-clock duration of the episode in seconds.
float64 duration
string status
