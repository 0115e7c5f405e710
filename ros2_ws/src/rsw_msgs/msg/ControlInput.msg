# Control input u(k) computed by the controller for step k.
std_msgs/Header header
uint64 k
float64[] u
# sigma_bar(k): the mode whose gain the controller used, 1-based.
uint8 controller_mode
# True when the packet of step k was dropped and the controller acted on the held xbar.
bool held
