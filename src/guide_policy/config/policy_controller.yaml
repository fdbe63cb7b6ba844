# Policy controller (ros2 run guide_policy policy_controller --ros-args --params-file ...).
# Goal frames on goal_path: `goal_start` (or empty) is placed at the person's predicted pose when
# the episode starts; `hppn_episode` is taken as is (the robot at START is the origin).
policy_controller:
  ros__parameters:
    policy_checkpoint: runs/policy_g_only/policy.pt  # policy (train_policy or train_baseline)
    hppn_checkpoint: runs/hppn.pt  # the HPPN the policy was trained with (hppn_node's); else refused
    step_s: 0.25                   # control step, s (the HPPN's 4 Hz step)
    stale_steps: 2                 # an hppn/state older than this many steps aborts and stops
    max_steps: 100                 # an episode stops after this many commands (the paper's cap)
    start_timeout_s: 1.0           # wait for hppn_node's reset after START before resending, s
    start_retries: 3               # START resends before the episode aborts
    stop_on_stale_input: true      # abort when the HPPN stepped on stale depth or force input
    check_rate_hz: 20.0            # watchdog re-decisions per second (stale state -> stop)
    depth_height_px: 480           # depth image height, px (the classical guide reads depth)
    depth_width_px: 640            # depth image width, px (the Xtion's)
    person_check: true             # judge the HPPN's person against the camera's (person_trust)
    person_agree_m: 0.35           # camera and HPPN agree within this, m; else not trusted
    person_slow_mean_radps: 3.25   # mean wheel speed at most this while not trusted or refusing, rad/s
    person_stop_left_m: 1.0        # no stop with more goal than this ahead by measurement, m
    person_lead_m: 0.7             # how far the person walks behind the robot, m
    participant_id: ''             # participant id put in the episode events
    goal_path_id: ''               # goal id put in the episode events
