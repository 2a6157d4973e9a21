# Published by the learner when it starts or ends an episode in one environment, so that
# recorders and viewers find episode boundaries, and each episode's phase, without guessing
# from counters. The environment's own EpisodeSummary (on its `episode` topic) reports the
# episode from the environment's side; this message adds what only the learner knows.

uint8 EVENT_START = 0
uint8 EVENT_END = 1

uint8 PHASE_TRAIN = 0
uint8 PHASE_EVAL = 1

std_msgs/Header header
uint8 event
uint8 phase
# The learner's episode counter for this environment, from 0; START and END of one episode
# carry the same value.
uint64 episode
# Namespace of the environment without leading slash ("" = the learner's own namespace).
string env_namespace
string task
# Seed the episode was reset with; -1 when unseeded.
int64 seed
# Set on EVENT_END only: steps run, sum of the rewards, success at the last step.
uint32 steps
float64 episode_return
bool is_success
