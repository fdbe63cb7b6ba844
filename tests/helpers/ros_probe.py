"""A test-side rclpy node in its own context and domain, spun in a background thread."""

import threading

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from helpers.procs import wait_for


class RosProbe:
    """Publish to and record from the nodes under test over real DDS."""

    def __init__(self, domain_id, name='probe'):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self.messages = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self.context.ok():
                    raise

    def record(self, msg_type, topic, qos=10):
        """Keep every message on topic; return the list they land in."""
        with self._lock:
            store = self.messages.setdefault(topic, [])

        def callback(msg):
            with self._lock:
                store.append(msg)

        self.node.create_subscription(msg_type, topic, callback, qos)
        return store

    def received(self, topic):
        with self._lock:
            return list(self.messages.get(topic, []))

    def wait_message(self, topic, predicate=lambda m: True, deadline_s=60.0, after=0):
        """Wait for a message on topic (index >= after) that satisfies predicate."""
        def found():
            return next((m for m in self.received(topic)[after:] if predicate(m)), None)
        return wait_for(found, deadline_s, what=f'a matching message on {topic}')

    def publisher(self, msg_type, topic, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_subscribers(self, publisher, deadline_s=60.0):
        wait_for(lambda: publisher.get_subscription_count() > 0, deadline_s,
                 what=f'a subscriber on {publisher.topic_name}')

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(5.0)
