"""Publish the sample of every guide_msgs type on /sample/<Type> until stopped.

Run as its own process by tests/test_msgs_dds.py; the subscriber is another
process, so the messages cross real DDS.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from helpers.msg_samples import GUIDE_MSG_TYPES, message_class, sample


def main():
    seed = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node('sample_publisher')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {name: node.create_publisher(message_class(name), f'/sample/{name}', qos)
            for name in GUIDE_MSG_TYPES}
    msgs = {name: sample(name, seed) for name in GUIDE_MSG_TYPES}

    def publish_all():
        for name, pub in pubs.items():
            pub.publish(msgs[name])

    node.create_timer(0.1, publish_all)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
