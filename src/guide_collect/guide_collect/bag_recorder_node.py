"""bag_recorder: records the session topics into a rosbag2 bag with rosbags.

Subscribes every topic of guide_common.bag_layout in serialised form and writes
the CDR bytes as received, with the receive time as log time; the same topics
`ros2 bag record` takes on the robot laptop. The bag is closed cleanly on
SIGINT, SIGTERM or an error, so nothing recorded is lost: a stop signal never
cuts a write in half (ros_util.deferred_stop), and signals during the shutdown
are ignored (ros_util.spin_node), so the close always runs to its end.

A SIGKILL (or OOM, or power loss) cannot be caught: the bag is written
crash-safe instead (bag_writer.RECORDER_FLUSH). Every /episode event is on disk
before the next message is taken, and nothing waits in memory for more than
FLUSH_TICK_S after RECORDER_FLUSH.period_s (1.5 s), so a kill loses at most the
episode in progress, and of it at most its last 1.5 s; guide_common.dataset reads
the episodes before it back whole.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from guide_common import bag_layout, params, ros_util
from guide_common.bag_writer import RECORDER_FLUSH, SessionWriter

PARAMETERS = (
    params.Param('path', 'bags/session', 'bag folder to create (must not exist)',
                 params.NewPath()),
    params.Param('storage', 'mcap', "'mcap' or 'sqlite3'", params.OneOf('mcap', 'sqlite3')),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""
FLUSH_TICK_S = 0.5
"""How often a quiet bag is checked for data older than RECORDER_FLUSH.period_s, s."""


class BagRecorderNode(Node):
    def __init__(self):
        super().__init__('bag_recorder')
        p = ros_util.declare_parameters(self, PARAMETERS)
        path, storage = p.path, p.storage
        self._closed = False
        self.counts = dict.fromkeys(bag_layout.TOPICS, 0)
        self.writer = SessionWriter(path, storage, flush=RECORDER_FLUSH).open()
        try:
            for topic, msgtype in bag_layout.TOPICS.items():
                qos = ros_util.SENSOR_QOS if topic == bag_layout.DEPTH else \
                    ros_util.COMMAND_QOS
                self.create_subscription(ros_util.message_class(msgtype), topic.lstrip('/'),
                                         self._callback(topic), qos, raw=True)
            self.path = path
            self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            self.create_timer(1.0, self._publish_diagnostics)
            self.create_timer(FLUSH_TICK_S, self._flush_if_due)
        except BaseException:
            self.writer.close()  # spin_node has no node to shut down: close the bag here
            raise
        self.get_logger().info(f'recording {len(bag_layout.TOPICS)} topics to {path} '
                               f'({storage})')

    def _flush_if_due(self):
        """Flush a quiet bag too: writes check the period only when a message comes."""
        if self._closed:
            return
        with ros_util.deferred_stop():
            self.writer.flush_if_due(self.get_clock().now().nanoseconds)

    def _publish_diagnostics(self):
        values = {'path': self.path, 'messages': self.writer.messages,
                  'flushed_messages': self.writer.flushed_messages,
                  'bytes': self.writer.bytes, **self.counts}
        self.diag_pub.publish(ros_util.diagnostic(self, 'bag', ros_util.OK, 'recording',
                                                  values))

    def _callback(self, topic):
        def write(data: bytes):
            if self._closed:
                return
            with ros_util.deferred_stop():  # a signal here is raised after the write
                self.writer.write(topic, self.get_clock().now().nanoseconds, data)
                self.counts[topic] += 1
        return write

    def shutdown(self):
        """Close the bag (idempotent) and say what it holds."""
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        summary = ', '.join(f'{t} {n}' for t, n in self.counts.items())
        self.get_logger().info(f'bag closed: {self.writer.messages} messages ({summary})')


def main(args=None):
    sys.exit(ros_util.spin_node(BagRecorderNode, args))
