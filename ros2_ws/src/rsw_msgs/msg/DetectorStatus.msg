# The residual detector's state after slot k (on /rsw/detector/status; only with a scenario `detector` block).
std_msgs/Header header
uint64 k
# A residual was computed: slots k-1 and k both delivered a packet.
bool tested
# The normalized residual z = r^T Sigma^-1 r of the one-step predictor (0 when untested).
float64 z
# The detector's statistic (chi2: z; window_chi2: the window's sum; cusum: S before its restart),
# whether it is defined at k (a tested slot; window_chi2: a full window) and whether it raised an alarm.
float64 statistic
bool defined
bool alarm
# The threshold the statistic is tested against.
float64 threshold
