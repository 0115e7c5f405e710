# What the plant applied at step k in real-time mode (one per step on /rsw/plant/applied).
std_msgs/Header header
uint64 k
# The input actually applied: u(k) if it arrived before the deadline, else the miss policy's.
float64[] u
# True when u(k) did not arrive before the step's deadline (a DoS drop shows up here too).
bool deadline_miss
# Monotonic clock of the plant's tick for step k, nanoseconds (for period jitter).
uint64 tick_ns
