# Random-guidance data collection (ros2 run guide_collect random_guidance --ros-args --params-file ...).
random_guidance:
  ros__parameters:
    seed: 0                        # session seed (the offline collector draws the same)
    participant_index: 0           # participant index, for ids and the seed
    participant_id: ''             # participant id ('' : P<index>)
    episodes: 10                   # episodes to run, then exit (the paper: 140 per person)
    rest_s: 2.0                    # stopped time between episodes, s
    wait_for_subscribers_s: 30.0   # how long to wait for the subscribers and a first message on every sensor topic, s
    settle_s: 2.0                  # wait after that, before the first episode, s
    episode_subscribers: 1         # subscribers of episode to wait for (recorder + participant: 2), so no START is lost
    wheel_min_radps: 2.5           # slowest wheel speed drawn, rad/s (the paper: 2.5)
    wheel_max_radps: 5.0           # fastest wheel speed drawn, rad/s (the paper: 5)
    hold_min_steps: 4              # shortest hold of a speed pair, steps (1 s)
    hold_max_steps: 20             # longest hold of a speed pair, steps (5 s)
    episode_min_s: 15.0            # shortest episode, s
    episode_max_s: 30.0            # longest episode, s
    step_s: 0.25                   # control period, s
    sensor_timeout_s: 1.5          # silence of a watched stream (force, depth, mocap, odom) or between own ticks that aborts the episode, s
