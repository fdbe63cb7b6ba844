# Simulated participant (ros2 run guide_sim participant --ros-args --params-file ...).
participant:
  ros__parameters:
    seed: 0                        # population seed: the same seed, the same people
    participant_index: 0           # which person of the population (P00, P01, ...)
    rate_hz: 20.0                  # simulation steps per second (fixed dt = 1 / rate)
