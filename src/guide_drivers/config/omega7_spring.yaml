# Omega.7 spring handle (ros2 run guide_drivers omega7_spring --ros-args --params-file ...).
omega7_spring:
  ros__parameters:
    backend: dhd                   # 'dhd': Force Dimension SDK; 'sim': simulated handle
    k_npm: 500.0                   # the paper's planar spring toward the origin, N/m
    k_z_npm: 2000.0                # stiff spring holding the handle to the horizontal plane, N/m
    damping_nspm: 5.0              # damping of the rendered force, N*s/m
    max_force_n: 12.0              # force saturation of the device, N (reached at 2.4 cm)
    haptic_rate_hz: 1000.0         # haptic loop rate, Hz
    publish_rate_hz: 4.0           # handle/force and handle/position rate (the 4 Hz sample)
    fast_rate_hz: 50.0             # handle/force_fast rate, Hz (0: off)
    frame_id: handle               # frame of the force and position
    # The deadman is on by default: a blind person holds this guide, and the wheel driver moves
    # only while these heartbeats say "gripped"; silence (this node dead) reads as let go.
    grip_check: true               # publish handle/grip heartbeats from the device's button
    grip_rate_hz: 20.0             # handle/grip heartbeat rate, Hz (driver's timeout: 0.5 s)
    device_index: -1               # DHD device index (-1: the first found)
