# Session recorder (ros2 run guide_collect bag_recorder --ros-args --params-file ...).
bag_recorder:
  ros__parameters:
    path: bags/session             # bag folder to create (must not exist)
    storage: mcap                  # 'mcap' or 'sqlite3'
