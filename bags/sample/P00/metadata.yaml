rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 20000000000
  files:
  - duration:
      nanoseconds: 20000000000
    message_count: 520
    path: P00.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 520
  relative_file_paths:
  - P00.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 4
    topic_metadata:
      name: /episode
      offered_qos_profiles: []
      serialization_format: cdr
      type: guide_msgs/msg/EpisodeEvent
      type_description_hash: 
        RIHS01_7e90c2b8c32fd731b8b3fef378adf37ac21ee42af76f3312e80503b1a7762110
  - message_count: 74
    topic_metadata:
      name: /wheel_cmd
      offered_qos_profiles: []
      serialization_format: cdr
      type: guide_msgs/msg/WheelCommand
      type_description_hash: 
        RIHS01_6b2fd1f782ef5f270a0f53bc5dd2374bac14d59b1a436ab29a349ab0a627dbd2
  - message_count: 72
    topic_metadata:
      name: /robot_motion
      offered_qos_profiles: []
      serialization_format: cdr
      type: guide_msgs/msg/RobotMotion
      type_description_hash: 
        RIHS01_18a23266ffe84a054d488f74a455699ec0ed58edfb9a064b356bd5362790094a
  - message_count: 74
    topic_metadata:
      name: /odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 74
    topic_metadata:
      name: /handle/force
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 74
    topic_metadata:
      name: /camera/depth/image_raw/compressedDepth
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CompressedImage
      type_description_hash: 
        RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a
  - message_count: 74
    topic_metadata:
      name: /mocap/robot
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 74
    topic_metadata:
      name: /mocap/human
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  version: 9
