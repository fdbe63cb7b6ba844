"""Subscribe to /sample/<Type> for every guide_msgs type; print each first message as JSON.

Exits once one message of every type has arrived.
"""

import json
import sys

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from helpers.msg_samples import GUIDE_MSG_TYPES, message_class, to_plain


def main():
    rclpy.init()
    node = rclpy.create_node('sample_listener')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received = {}

    def make_callback(name):
        def callback(msg):
            if name not in received:
                received[name] = to_plain(msg)
                sys.stdout.write(json.dumps({'type': name, 'msg': received[name]}) + '\n')
                sys.stdout.flush()
        return callback

    subs = [node.create_subscription(message_class(n), f'/sample/{n}', make_callback(n), qos)
            for n in GUIDE_MSG_TYPES]
    try:
        while rclpy.ok() and len(received) < len(GUIDE_MSG_TYPES):
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        del subs
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
