# Ground truth of what the attacker did at step k (recorded; the controller never reads it).
std_msgs/Header header
uint64 k
# alpha(k): deception attempted.
bool deception
# beta(k): the packet was dropped.
bool dos
# The injected value when deception was attempted (even if DoS then dropped it), else empty.
float64[] x_a
