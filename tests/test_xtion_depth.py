"""The xtion_depth node with its simulated camera: move the torso, see the image change."""

from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from guide_common.depth_codec import decode_png
from guide_common.ros_util import SENSOR_QOS
from helpers.procs import wait_for


@pytest.fixture
def xtion(launcher):
    proc = launcher.run_node('guide_drivers', 'xtion_depth', params={'backend': 'sim',
                                                                      'rate_hz': 8.0})
    proc.wait_line('sim depth camera open')
    return proc


def as_array(msg: Image):
    return np.frombuffer(bytes(msg.data), dtype=np.uint16).reshape(msg.height, msg.width)


def place(probe, pub, x, y):
    msg = PoseStamped()
    msg.header.frame_id = 'base_link'
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    pub.publish(msg)


def torso_columns(depth):
    """Columns whose centre row sees something within 1.2 m (the torso)."""
    row = depth[depth.shape[0] // 3]
    return np.nonzero((row > 0) & (row < 1200))[0]


def test_moving_the_torso_moves_it_in_the_depth_image(probe, xtion):
    images = probe.record(Image, 'camera/depth/image_raw', SENSOR_QOS)
    infos = probe.record(CameraInfo, 'camera/depth/camera_info', SENSOR_QOS)
    compressed = probe.record(CompressedImage, 'camera/depth/image_raw/compressedDepth',
                              SENSOR_QOS)
    pub = probe.publisher(PoseStamped, 'sim/person_pose')
    probe.wait_subscribers(pub)

    place(probe, pub, -0.8, 0.25)    # behind the robot, to its left
    wait_for(lambda: images and torso_columns(as_array(images[-1])).size > 50,
             what='the torso in view')
    n = len(images)
    wait_for(lambda: len(images) > n + 1, what='a frame rendered after the move')
    left = as_array(images[-1])
    assert left.shape == (480, 640) and images[-1].encoding == '16UC1'
    # Looking backward, the robot's left is the image's right.
    assert torso_columns(left).mean() > 320

    place(probe, pub, -0.8, -0.25)
    n = len(images)
    wait_for(lambda: len(images) > n + 1 and torso_columns(as_array(images[-1])).mean() < 320,
             what='the torso to move to the image left')
    right = as_array(images[-1])
    row = right.shape[0] // 3
    assert np.median(right[row, torso_columns(right)]) == pytest.approx(800 - 125, abs=60)
    assert (right == 0).any(), 'a structured-light sensor has holes'
    assert infos[-1].k[0] > 500 and infos[-1].width == 640
    wait_for(lambda: compressed, what='the compressed copy')
    assert compressed[-1].format == '16UC1; compressedDepth png'
    assert decode_png(compressed[-1].data).shape == (480, 640)


def test_without_a_camera_the_node_exits_with_a_clear_error(launcher, tmp_path):
    proc = launcher.run_node('guide_drivers', 'xtion_depth', params={
        'backend': 'openni2', 'library_path': str(tmp_path)})
    assert proc.popen.wait(60) == 1
    text = proc.text()
    assert 'FATAL' in text and ('openni' in text.lower())
