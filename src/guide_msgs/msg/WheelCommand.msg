# Wheel goal speeds for the Stella B2 differential base, as the policy or the
# data-collection node decides them every 250 ms control step.
#
# Speeds are at the wheel (after the gearbox), in rad/s; positive drives the
# robot forward. The wheel driver clamps them to its configured maximum and
# stops the base when stop_degree exceeds STOP_THRESHOLD.

float64 STOP_THRESHOLD = 0.5

# stamp: when the command was decided; frame_id: base_link.
std_msgs/Header header
# Left wheel goal speed, rad/s at the wheel.
float64 left_wheel_radps
# Right wheel goal speed, rad/s at the wheel.
float64 right_wheel_radps
# Degree of stopping in [0, 1]; the base stops when it is above STOP_THRESHOLD.
float64 stop_degree
