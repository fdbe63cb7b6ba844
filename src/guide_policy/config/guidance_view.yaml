# The guidance view for RViz and Foxglove (ros2 run guide_policy guidance_view --ros-args --params-file ...).
guidance_view:
  ros__parameters:
    frame_id: hppn_episode         # the HPPN's episode frame (hppn_node's episode_frame)
    force_scale_m_per_n: 0.05      # drawn arrow length per newton of handle force, m/N
    person_radius_m: 0.2           # radius of the person's drawn torso, m
