"""xtion_depth: publishes the backward Xtion's depth image at the 4 Hz sample rate.

camera/depth/image_raw (sensor_msgs/Image, 16UC1, mm, sensor-data QoS),
camera/depth/camera_info, and, with publish_compressed, camera/depth/image_raw/
compressedDepth (sensor_msgs/CompressedImage, PNG) for recording. With backend
'sim' the image shows the person at sim/person_pose (geometry_msgs/PoseStamped
in base_link); with 'openni2' it comes from the device, reopened on loss.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from guide_common import paper, params, ros_util
from guide_common.depth_codec import COMPRESSED_DEPTH_FORMAT, encode_png
from guide_common.geometry import yaw_of_quaternion
from guide_drivers.xtion.depth_render import Body, CameraModel
from guide_drivers.xtion.device import DepthDeviceError, OpenNI2Xtion, SimulatedXtion


def camera_info(camera: CameraModel, header) -> CameraInfo:
    f = camera.focal_px
    info = CameraInfo(header=header, width=camera.width_px, height=camera.height_px,
                      distortion_model='plumb_bob')
    info.d = [0.0] * 5
    info.k = [f, 0.0, camera.cx, 0.0, f, camera.cy, 0.0, 0.0, 1.0]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [f, 0.0, camera.cx, 0.0, 0.0, f, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


def depth_image(depth_mm, header) -> Image:
    return Image(header=header, height=depth_mm.shape[0], width=depth_mm.shape[1],
                 encoding='16UC1', is_bigendian=0, step=2 * depth_mm.shape[1],
                 data=depth_mm.tobytes())


P = params.Param
OPENNI2_MODES = ((640, 480), (320, 240), (160, 120))
"""Depth modes (width, height) of the Xtion through OpenNI2: VGA, QVGA, QQVGA."""
PARAMETERS = (
    P('backend', 'openni2', "'openni2': a real Xtion; 'sim': rendered",
      params.OneOf('openni2', 'sim')),
    P('rate_hz', 1.0 / paper.STEP_S, 'publication rate, Hz (the device runs at 30)',
      params.positive(30.0, 'Hz')),
    P('frame_id', 'camera_depth_optical_frame', 'optical frame', params.FrameId()),
    P('publish_compressed', True, 'also publish the PNG compressedDepth copy', params.Flag()),
    P('reconnect_s', 1.0, 'wait before reopening a lost device, s', params.positive(60.0, 's')),
    P('width_px', paper.DEPTH_WIDTH_PX, 'image width, px', params.Integer(16, 1280, 'px')),
    P('height_px', paper.DEPTH_HEIGHT_PX, 'image height, px', params.Integer(16, 1024, 'px')),
    P('library_path', '/usr/lib/x86_64-linux-gnu', 'folder of libOpenNI2.so',
      params.ExistingFolder(), when=('backend', ('openni2',))),
    P('device_uri', '', "device URI, '.oni' file, or '' for the first", params.Text()),
    P('seed', 0, '(sim) noise seed', params.Integer(0, 2 ** 63 - 1)),
    P('sim_torso_half_width_m', Body().half_width_m,
      '(sim) half shoulder width of the simulated person, m', params.positive(1.0, 'm')),
    P('sim_hand_side', 1.0, '(sim) +1: the right hand holds the handle, -1: the left',
      params.OneOf(1.0, -1.0)),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


def _mode(p):
    """Refuse a size the real camera does not stream."""
    size = (p['width_px'], p['height_px'])
    if p['backend'] == 'openni2' and size not in OPENNI2_MODES:
        return [f'width_px x height_px ({size[0]} x {size[1]}) must be one of '
                + ', '.join(f'{w} x {h}' for w, h in OPENNI2_MODES) + ' with backend openni2']
    return []


CROSS_CHECKS = (_mode,)


class XtionNode(Node):
    def __init__(self):
        super().__init__('xtion_depth')
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        backend, rate_hz = p.backend, p.rate_hz
        self.frame_id, self.publish_compressed = p.frame_id, p.publish_compressed
        self.reconnect_s = p.reconnect_s
        self.camera = CameraModel(width_px=p.width_px, height_px=p.height_px)
        if backend == 'sim':
            self.device = SimulatedXtion(self.camera, seed=p.seed)
            self.device.body = Body(half_width_m=p.sim_torso_half_width_m)
            self.device.render_kwargs = {'hand_side': p.sim_hand_side}
            self.create_subscription(PoseStamped, 'sim/person_pose', self._on_person,
                                     ros_util.COMMAND_QOS)
        else:
            self.device = OpenNI2Xtion(p.library_path, p.device_uri, self.camera.width_px,
                                       self.camera.height_px)
        self.image_pub = self.create_publisher(Image, 'camera/depth/image_raw',
                                               ros_util.SENSOR_QOS)
        self.info_pub = self.create_publisher(CameraInfo, 'camera/depth/camera_info',
                                              ros_util.SENSOR_QOS)
        self.compressed_pub = self.create_publisher(
            CompressedImage, 'camera/depth/image_raw/compressedDepth', ros_util.SENSOR_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.device.open()
        self._open = True
        self._frames = 0
        self._retry_at = None
        self._last_error = ''
        self.get_logger().info(f'{backend} depth camera open, publishing at {rate_hz:.1f} Hz')
        self.create_timer(1.0 / rate_hz, self._publish)
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_person(self, msg: PoseStamped):
        p = msg.pose.position
        refusal = self.device.set_person(p.x, p.y, yaw_of_quaternion(msg.pose.orientation))
        if refusal:
            self.get_logger().warning(refusal, throttle_duration_sec=1.0)

    def _publish(self):
        now = self.get_clock().now()
        if not self._open:
            if now.nanoseconds * 1e-9 < self._retry_at:
                return
            try:
                self.device.open()
                self._open = True
                self.get_logger().info('depth camera reopened')
            except DepthDeviceError as err:
                self._failed(str(err), now)
                return
        try:
            depth = self.device.read_mm()
        except DepthDeviceError as err:
            self.device.close()
            self._open = False
            self._failed(str(err), now)
            return
        header = Image().header
        header.stamp = now.to_msg()
        header.frame_id = self.frame_id
        self.image_pub.publish(depth_image(depth, header))
        self.info_pub.publish(camera_info(self.camera, header))
        if self.publish_compressed:
            self.compressed_pub.publish(CompressedImage(header=header,
                                                        format=COMPRESSED_DEPTH_FORMAT,
                                                        data=encode_png(depth)))
        self._frames += 1

    def _failed(self, text, now):
        self._last_error = text
        self._retry_at = now.nanoseconds * 1e-9 + self.reconnect_s
        self.get_logger().error(f'{text}; retrying in {self.reconnect_s:.1f} s')
        self._publish_diagnostics()

    def _publish_diagnostics(self):
        level, message = (ros_util.OK, 'streaming') if self._open else \
            (ros_util.ERROR, f'no device: {self._last_error}')
        self.diag_pub.publish(ros_util.diagnostic(self, 'depth', level, message, {
            'frames': self._frames, 'last_error': self._last_error}))

    def shutdown(self):
        self.device.close()


def main(args=None):
    sys.exit(ros_util.spin_node(XtionNode, args))
