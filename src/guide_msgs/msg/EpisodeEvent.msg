# Start or end of one guidance episode, for data collection and for resetting
# the HPPN and the policy. The dataset reader splits bags into episodes on these.

uint8 START = 0
# The episode ended as planned (its duration elapsed or the goal was reached).
uint8 STOP = 1
# The episode was cut short (a fault, a safety stop, the operator); its data is
# kept in the bag but the reader skips it.
uint8 ABORT = 2

# stamp: when the event happened.
std_msgs/Header header
# START, STOP or ABORT.
uint8 event
# Episode number within the session, from 0.
uint32 episode_id
# Participant identifier, e.g. "P03" (empty when unknown).
string participant_id
# Goal path identifier (empty during random-guidance collection).
string goal_path_id
# Free-text reason, filled for ABORT.
string reason
