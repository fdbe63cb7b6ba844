# Stella B2 wheel driver (ros2 run guide_drivers stella_b2_driver --ros-args --params-file ...).
stella_b2_driver:
  ros__parameters:
    backend: serial                # 'serial': a real port; 'sim': simulated controller on a pty
    port: /dev/ttyUSB0             # serial device of the B2 controller
    baud: 115200                   # B2: 115200 8N1
    wheel_radius_m: 0.0752         # wheel radius, m
    wheelbase_m: 0.289             # distance between the wheels, m
    gear_ratio: 13.71              # motor revolutions per wheel revolution (spec 14)
    encoder_counts_per_motor_rev: 1024  # encoder counts per motor revolution (PPR 256 x 4)
    left_sign: 1                   # +1 if positive CV on the left motor drives forward
    right_sign: 1                  # +1 if positive CV on the right motor drives forward
    max_wheel_radps: 5.0           # clamp, rad/s at the wheel (the paper's range tops at 5)
    reject_wheel_radps: 10.0       # above this a command is refused and the base stops, rad/s
    command_timeout_s: 0.5         # watchdog: two 250 ms control periods without a command
    stop_threshold: 0.5            # stop_degree above this stops the base
    reply_timeout_s: 0.1           # wait for a controller reply, s
    max_failures: 3                # failed exchanges in a row before the port is reopened
    reconnect_min_s: 0.5           # first reconnect back-off, s
    reconnect_max_s: 5.0           # longest reconnect back-off, s
    stop_mode: 3                   # CSTOP mode: 1 free-wheel, 2 hold, 3 decelerate then hold
    control_rate_hz: 20.0          # control exchanges (CV+E or GENC/GSTATE) per second
    step_s: 0.25                   # robot_motion period, s
    odom_frame: odom               # frame of the odometry pose
    base_frame: base_link          # frame of the robot
    grip_check: false              # stop while handle/grip says the user let go
