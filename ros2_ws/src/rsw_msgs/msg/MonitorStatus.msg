# The online attack monitor's view after slot k (one per step on /rsw/monitor/status).
# It sees only what the controller sees: the packet or lost-slot notice of slot k and u(k).
uint8 VERDICT_LOST=0
uint8 VERDICT_UNTESTED=1
uint8 VERDICT_CONSISTENT=2
uint8 VERDICT_FLAGGED=3
uint8 ALARM_DOS=1
uint8 ALARM_DECEPTION=2
uint8 ALARM_BOUND=4
std_msgs/Header header
uint64 k
# Slot k: lost, untested (no verified prediction), consistent with the model, or flagged as false.
uint8 verdict
# ||y(k) - prediction of the nominal model||; NaN when there was no prediction.
float64 residual
# DoS: lost slots over all slots, 95 % Wilson interval, and the same over the last `window` slots.
uint64 slots
uint64 lost
float64 dos_rate
float64 dos_low
float64 dos_high
float64 dos_window_rate
float64 dos_window_low
float64 dos_window_high
# Deception among tested delivered packets (flagged over tested), intervals as above.
uint64 tested
uint64 flagged
float64 deception_rate
float64 deception_low
float64 deception_high
float64 deception_window_rate
float64 deception_window_low
float64 deception_window_high
# Flagged packets whose ||x|| exceeds the design's deception bound.
uint64 beyond_bound
# Alarm bits (ALARM_*): the estimates have left the rates/bound the controller was designed for.
uint8 alarm
# Sample counts of the windowed estimates (slots, and tested packets, in the last `window` slots).
uint64 window_slots
uint64 window_tested
