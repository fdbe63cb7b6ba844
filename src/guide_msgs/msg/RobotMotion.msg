# The robot's own motion over one control step, expressed in the robot frame
# at the start of the step (x forward, y left, REP 103). The HPPN's robot part
# learns to predict this from the action alone.

# stamp: end of the step; frame_id: base_link (of the step's start).
std_msgs/Header header
# Forward displacement over the step, m.
float64 dx_m
# Leftward displacement over the step, m.
float64 dy_m
# Heading change over the step, rad (counter-clockwise positive).
float64 dtheta_rad
# Length of the step, s.
float64 dt_s
