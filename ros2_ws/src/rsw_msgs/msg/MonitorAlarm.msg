# An alarm of the online attack monitor raised or cleared at step k (on /rsw/monitor/alarm).
uint8 KIND_DOS=1
uint8 KIND_DECEPTION=2
uint8 KIND_BOUND=4
std_msgs/Header header
uint64 k
uint8 kind
# true: raised at k; false: cleared at k.
bool raised
# The estimate that crossed, its interval at the alarm's z, and the design value it is tested against
# (KIND_BOUND: the count of flagged packets beyond the bound, NaN interval, the bound).
float64 estimate
float64 low
float64 high
float64 design
