# Xtion depth publisher (ros2 run guide_drivers xtion_depth --ros-args --params-file ...).
xtion_depth:
  ros__parameters:
    backend: openni2               # 'openni2': a real Xtion; 'sim': rendered person
    rate_hz: 4.0                   # publication rate, Hz (the device itself runs at 30 fps)
    frame_id: camera_depth_optical_frame  # optical frame of the image
    publish_compressed: true       # also publish the PNG compressedDepth copy for recording
    reconnect_s: 1.0               # wait before reopening a lost device, s
    width_px: 640                  # image width, px
    height_px: 480                 # image height, px
    library_path: /usr/lib/x86_64-linux-gnu  # folder holding libOpenNI2.so
    device_uri: ''                 # device URI or .oni file; '' opens the first device
    seed: 0                        # (sim) noise seed
    sim_torso_half_width_m: 0.23   # (sim) half shoulder width of the simulated person, m
    sim_hand_side: 1.0             # (sim) +1: the right hand holds the handle, -1: the left
