# What the person holding the handle does in one 250 ms step, as the robot
# senses it: the force they apply to the Omega.7 handle and the VAE latent of
# the backward depth image of their torso. These are the HPPN's response inputs.

# stamp: the step time; frame_id: handle (x forward, y left, origin at the
# spring's rest point).
std_msgs/Header header
# Force the user applies to the handle along x (forward), N.
float64 force_x_n
# Force the user applies to the handle along y (left), N.
float64 force_y_n
# 16-d latent of the depth image (VAE mean), dimensionless.
float32[16] depth_latent
# True when the depth image behind the latent is older than two steps.
bool depth_stale
# True when no handle force arrived in the last two steps.
bool force_stale
