"""depth_probe: does the depth image get through the middleware, and how late.

`ros2 run guide_bringup depth_probe listen --window-s 30` on the robot (beside the running
camera) counts the frames of camera/depth/image_raw whose stamps fall between two of the
camera's /diagnostics reports WINDOW_S apart, against the camera's own published-frame count
in those reports, and prints one JSON line: published, received, their ratio, and the
latency from the frame's stamp to its arrival (median, p95, max; one clock, one machine).
With the real camera the stamp is taken before the frame is read, so that latency includes
the read (the simulated camera's render, about 10 ms).

`depth_probe send` stands in for the camera where only the middleware is measured
(bench/bench_depth_dds.py): it publishes a fixed 640 x 480 16UC1 image and a PNG copy of the
same size as the camera's, stamped just before publication, and the same /diagnostics
frame count, as node depth_sender.
"""

import argparse
import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CompressedImage, Image

from guide_common import ros_util
from guide_common.depth_codec import COMPRESSED_DEPTH_FORMAT

IMAGE_TOPIC = 'camera/depth/image_raw'
COMPRESSED_TOPIC = 'camera/depth/image_raw/compressedDepth'
SETTLE_S = 3.0
"""After the window's closing report, how long to wait for its last frames (best effort: a
frame not here by then is lost)."""


def frame_window(reports, first_stamp_ns, window_s):
    """Return the (opening, closing) reports: the first after first_stamp_ns, one window_s on.

    reports: [(stamp_ns, frames published so far)]. The camera counts a frame after
    publishing it and reports from the same thread, so the frames of (opening, closing] are
    exactly the frames its counts differ by. None while the window has not closed.
    """
    opening = next((r for r in reports if r[0] > first_stamp_ns), None)
    if opening is None:
        return None
    closing = next((r for r in reports if r[0] >= opening[0] + window_s * 1e9), None)
    return None if closing is None else (opening, closing)


def summary(frames, opening, closing, compressed=()):
    """Return published/received/ratio and latency (ms) of the frames in (opening, closing]."""
    inside = {s: r for s, r in frames if opening[0] < s <= closing[0]}
    published = closing[1] - opening[1]
    latency_ms = np.array([(r - s) * 1e-6 for s, r in inside.items()])
    packed = {s for s in compressed if opening[0] < s <= closing[0]}
    result = {'window_s': round((closing[0] - opening[0]) * 1e-9, 3), 'published': published,
              'received': len(inside), 'ratio': len(inside) / published if published else 0.0,
              'compressed_received': len(packed)}
    if latency_ms.size:
        result.update({'latency_ms_median': round(float(np.median(latency_ms)), 3),
                       'latency_ms_p95': round(float(np.percentile(latency_ms, 95)), 3),
                       'latency_ms_max': round(float(latency_ms.max()), 3)})
    return result


def _stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class Listener(Node):
    """Counts depth frames against the camera's /diagnostics; done once a window is counted."""

    def __init__(self, camera, window_s):
        super().__init__('depth_probe')
        self.window_s, self.status_name = window_s, f'{camera}: depth'
        self.frames, self.compressed, self.reports = [], [], []
        self.closed_at = None
        self.done = None
        self.create_subscription(Image, IMAGE_TOPIC, self._on_image, ros_util.SENSOR_QOS)
        self.create_subscription(CompressedImage, COMPRESSED_TOPIC, self._on_compressed,
                                 ros_util.SENSOR_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_image(self, msg):
        self.frames.append((_stamp_ns(msg.header), time.time_ns()))

    def _on_compressed(self, msg):
        self.compressed.append(_stamp_ns(msg.header))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == self.status_name:
                values = {kv.key: kv.value for kv in status.values}
                self.reports.append((_stamp_ns(msg.header), int(values['frames'])))

    def result(self):
        """Return the summary once the window closed and its frames had SETTLE_S to arrive."""
        if not self.frames:
            return None
        window = frame_window(self.reports, self.frames[0][0], self.window_s)
        if window is None:
            return None
        if self.closed_at is None:
            self.closed_at = time.monotonic()
        late = self.frames[-1][0] > window[1][0]
        if not late and time.monotonic() - self.closed_at < SETTLE_S:
            return None
        return summary(self.frames, *window, list(self.compressed))


class Sender(Node):
    """A camera stand-in: the image and a PNG-sized copy, stamped at publication."""

    def __init__(self, rate_hz, width, height, png_bytes):
        super().__init__('depth_sender')
        rng = np.random.default_rng(0)
        depth = rng.integers(500, 4000, (height, width), dtype=np.uint16)
        self.image = Image(height=height, width=width, encoding='16UC1', step=2 * width,
                           data=depth.tobytes())
        self.packed = CompressedImage(format=COMPRESSED_DEPTH_FORMAT,
                                      data=rng.integers(0, 256, png_bytes, np.uint8).tobytes())
        self.image_pub = self.create_publisher(Image, IMAGE_TOPIC, ros_util.SENSOR_QOS)
        self.packed_pub = self.create_publisher(CompressedImage, COMPRESSED_TOPIC,
                                                ros_util.SENSOR_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.frames = 0
        self.create_timer(1.0 / rate_hz, self._publish)
        self.create_timer(1.0, self._report)

    def _publish(self):
        stamp = self.get_clock().now().to_msg()
        self.image.header.stamp = self.packed.header.stamp = stamp
        self.image_pub.publish(self.image)
        self.packed_pub.publish(self.packed)
        self.frames += 1

    def _report(self):
        self.diag_pub.publish(ros_util.diagnostic(self, 'depth', ros_util.OK, 'streaming',
                                                  {'frames': self.frames}))


def _listen(args):
    import rclpy

    rclpy.init()
    node = Listener(args.camera, args.window_s)
    print(f'listening for {args.window_s:.0f} s of {args.camera} frames', flush=True)
    try:
        result = None
        while rclpy.ok() and result is None:
            rclpy.spin_once(node, timeout_sec=0.1)
            result = node.result()
        print(json.dumps(result), flush=True)
        return 0
    except KeyboardInterrupt:
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    fmt = argparse.ArgumentDefaultsHelpFormatter
    parser = argparse.ArgumentParser(
        prog='depth_probe', description=__doc__.split('\n\n')[0], formatter_class=fmt,
        epilog='example: ros2 run guide_bringup depth_probe listen --window-s 30')
    sub = parser.add_subparsers(dest='mode', required=True)
    listen = sub.add_parser('listen', help='count frames against the camera; one JSON line',
                            formatter_class=fmt)
    listen.add_argument('--window-s', type=float, default=30.0,
                        help='how long to count, s')
    listen.add_argument('--camera', default='xtion_depth', help='node name of the camera')
    send = sub.add_parser('send', help='publish a camera stand-in', formatter_class=fmt)
    send.add_argument('--rate-hz', type=float, default=4.0, help='frames per second')
    send.add_argument('--width', type=int, default=640, help='image width, px')
    send.add_argument('--height', type=int, default=480, help='image height, px')
    send.add_argument('--png-bytes', type=int, default=115_000,
                      help='size of the compressed copy (a rendered frame: about 113 KB)')
    args, ros_args = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    if args.mode == 'listen':
        return _listen(args)
    return ros_util.spin_node(lambda: Sender(args.rate_hz, args.width, args.height,
                                             args.png_bytes), ['depth_sender', *ros_args],
                              name='depth_sender')


if __name__ == '__main__':
    sys.exit(main())
