# HPPN virtual human (ros2 run guide_sim virtual_human --ros-args --params-file ...).
virtual_human:
  ros__parameters:
    hppn_checkpoint: runs/hppn.pt  # HPPN checkpoint: the world (the robot part and the person)
    vae_checkpoint: runs/vae.pt    # the HPPN's VAE: decodes the predicted latent into depth images
    step_s: 0.25                   # HPPN step period, s (the paper's 4 Hz)
    depth_output: image            # 'image' (decoded depth), 'latent' (HumanResponse) or 'both'
    latent_topic: sim/depth_latent  # topic of the latent output (hppn_node's depth_latent_topic)
    start_response: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # force (2, N) + latent (16) at START
    start_relative_pose: [-0.7, 0.0, 0.0]  # person at START in the robot frame (x, y m, rad)
    command_timeout_s: 0.5         # no wheel command this long is a stop (the driver's watchdog)
