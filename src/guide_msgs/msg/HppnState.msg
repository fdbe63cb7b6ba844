# The HPPN's state after one step, as the linear policy reads it.
#
# hidden holds the 144 LSTM hidden values: the robot part's two layers of 8
# (indices 0..15, layer 0 first) then the human part's two layers of 64
# (indices 16..143, layer 0 first). Poses are planar.

uint32 HIDDEN_SIZE = 144
uint32 ROBOT_HIDDEN_SIZE = 16
uint32 HUMAN_HIDDEN_SIZE = 128

# stamp: the step time; frame_id: base_link.
std_msgs/Header header
# Step index since the episode started (0 at the first step).
uint32 step
# LSTM hidden values h of both parts, dimensionless.
float32[144] hidden
# Predicted human position in the robot frame, x forward (negative: behind), m.
float64 human_x_m
# Predicted human position in the robot frame, y left, m.
float64 human_y_m
# Predicted human heading relative to the robot heading, rad.
float64 human_theta_rad
# Dead-reckoned robot position in the episode frame (robot pose at episode start), x, m.
float64 robot_x_m
# Dead-reckoned robot position in the episode frame, y, m.
float64 robot_y_m
# Dead-reckoned robot heading in the episode frame, rad.
float64 robot_theta_rad
# True when the step used a depth image older than two steps (latent held).
bool depth_stale
# True when the step used a handle force older than two steps (force held).
bool force_stale
# True when the step had no valid wheel command newer than two steps: the driver's watchdog
# has stopped the base by then, so the step used a zero action (stopped), not the last one.
bool action_stale
