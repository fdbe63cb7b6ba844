"""virtual_human with depth_output image: its VAE loads and decodes the camera's depth images.

The closed-loop test runs it with depth_output latent only; this one starts the
installed node on random checkpoints with its config's default (image).
"""

from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from guide_common import paper
from guide_hppn import checkpoint
from guide_hppn.vae import VAE, VaeConfig
from helpers.hppn_models import random_hppn, save_hppn


def test_the_image_output_publishes_depth_decoded_by_the_vae(launcher, probe, tmp_path):
    hppn = save_hppn(random_hppn(), tmp_path / 'hppn.pt')
    vae, vae_path = VAE(VaeConfig(channels=8)), tmp_path / 'vae.pt'
    checkpoint.save(vae_path, 'vae', vae, {'model': vae.config.as_dict()})
    probe.record(Image, 'camera/depth/image_raw', qos_profile_sensor_data)
    world = launcher.run_node('guide_sim', 'virtual_human', params={
        'hppn_checkpoint': str(hppn), 'vae_checkpoint': str(vae_path), 'depth_output': 'image'})
    world.wait_line('stepping every', 60.0)
    image = probe.wait_message('camera/depth/image_raw', deadline_s=30.0)
    assert (image.encoding, image.height, image.width) == (
        '16UC1', paper.DEPTH_HEIGHT_PX, paper.DEPTH_WIDTH_PX)
    assert world.popen.poll() is None, world.text()
