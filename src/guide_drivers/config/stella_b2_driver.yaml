# Stella B2 wheel driver (ros2 run guide_drivers stella_b2_driver --ros-args --params-file ...).
# The driver refuses to start (one-line error, exit 1) when a value below is zero, negative,
# NaN or inconsistent; docs/safety.md lists what each safety parameter guards against. The wheel
# limits and the stop threshold are the command contract's (guide_common.command), not parameters.
stella_b2_driver:
  ros__parameters:
    backend: serial                # 'serial': a real port; 'sim': simulated controller on a pty
    port: /dev/ttyUSB0             # serial device of the B2 controller
    baud: 115200                   # B2: 115200 8N1
    wheel_radius_m: 0.0752         # wheel radius, m
    wheelbase_m: 0.289             # distance between the wheels, m
    gear_ratio: 13.71              # motor revolutions per wheel revolution (spec 14)
    encoder_counts_per_motor_rev: 1024  # encoder counts per motor revolution (PPR 256 x 4)
    left_sign: 1                   # +1 or -1: +1 if positive CV on the left motor drives forward
    right_sign: 1                  # +1 or -1: +1 if positive CV on the right motor drives forward
    command_timeout_s: 0.5         # watchdog: two 250 ms control periods without a command
    stamp_tolerance_s: 0.1         # clock offset allowed on command stamps: older than
                                   # command_timeout_s + this, or newer than this, is refused
                                   # (one host: 0; chrony-synced hosts stay within ms)
    reply_timeout_s: 0.1           # wait for a controller reply, s
    max_failures: 3                # failed exchanges in a row before the port is reopened
    reconnect_min_s: 0.5           # first reconnect back-off, s
    reconnect_max_s: 5.0           # longest reconnect back-off, s
    recover_exchanges: 10          # after a link fault, good exchanges in a row (0.5 s) to trust it
    escalate_faults: 3             # this many link fault episodes within escalate_window_s ...
    escalate_window_s: 10.0        # ... escalate to ERROR (s) ...
    quiet_period_s: 5.0            # ... and keep the base stopped until this long without a fault
    stop_mode: 3                   # CSTOP mode: 1 free-wheel, 2 hold, 3 decelerate then hold
    stop_confirm_s: 0.5            # a base still RUNNING this long after a stop gets it again, s
    stop_speed_tolerance_radps: 0.2  # encoder wheel speed below which the base counts stopped
    supervisor_timeout_s: 0.3      # heartbeat silence after which the supervisor process stops
                                   # the base (a frozen or killed driver), s
    control_rate_hz: 20.0          # control exchanges (CV+E or GENC/GSTATE) per second
    step_s: 0.25                   # robot_motion period, s
    odom_frame: odom               # frame of the odometry pose
    base_frame: base_link          # frame of the robot
    # The deadman is on by default: a blind person holds this guide, so the base must not move
    # unless someone is holding the handle, and a silent or dead handle node must read as "let
    # go", never as a last "gripped" that stands. Turn it off only on a bench with no one near.
    grip_check: true               # move only while handle/grip heartbeats say "gripped"
    grip_timeout_s: 0.5            # grip heartbeat (20 Hz) silence after which grip is lost, s
