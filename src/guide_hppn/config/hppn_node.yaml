# Live HPPN (ros2 run guide_hppn hppn_node --ros-args --params-file ...).
hppn_node:
  ros__parameters:
    hppn_checkpoint: runs/hppn.pt  # HPPN checkpoint (train_hppn)
    vae_checkpoint: runs/vae.pt    # VAE checkpoint (train_vae); must be the one the HPPN used
    step_s: 0.25                   # HPPN step period, s (the paper's 4 Hz)
    stale_steps: 2                 # inputs older than this many steps are stale (held)
    horizon_s: 2.0                 # length of the predicted path, s
    episode_frame: hppn_episode    # frame of the dead-reckoned poses (robot at episode start)
    depth_height_px: 480           # accepted depth image height, px (the Xtion's); others refused
    depth_width_px: 640            # accepted depth image width, px (the Xtion's); others refused
    depth_latent_topic: ''         # HumanResponse topic to take the depth latent from instead of depth
                                   # images ('': off; the virtual human's sim/depth_latent)
