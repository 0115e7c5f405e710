# One sample of the plant state as sent on the sensor-to-controller channel.
# On /rsw/controller/measurement an empty x marks a slot lost to DoS (mode = 0).
std_msgs/Header header
uint64 k
float64[] x
# sigma(k), 1-based as in the paper; 0 means "unknown" (lost slot).
uint8 mode
# 1: time-dependent law (Strategy 1); 2: state-dependent (Strategy 2 of the mixed law).
uint8 strategy
