"""Small rclpy helpers shared by the guide nodes: parameters, QoS, diagnostics, main()."""

import math
import signal

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.signals import SignalHandlerOptions

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
"""Commands, forces, events: reliable, keep last 10."""
SENSOR_QOS = qos_profile_sensor_data
"""Depth images: best effort, keep last 5."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Status that a late subscriber must still see."""

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def declare(node, name, default, description):
    """Declare a parameter with its description; return its value."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description))
    return node.get_parameter(name).value


def diagnostic(node, name, level, message, values):
    """Build a DiagnosticArray holding one status of this node."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(level=level, name=f'{node.get_name()}: {name}', message=message,
                              hardware_id=str(values.get('hardware_id', '')))
    status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
    array.status = [status]
    return array


def _text(value):
    if isinstance(value, float):
        return 'inf' if math.isinf(value) else f'{value:.3f}'
    return str(value)


WAKE_S = 0.2
"""Longest a node's executor waits before checking for SIGINT/SIGTERM, s."""


class StopRequested(BaseException):
    """SIGINT or SIGTERM arrived: leave spin and shut down in order."""


def _raise_stop(signum, frame):
    raise StopRequested(signal.Signals(signum).name)


def spin_node(node_factory, args=None):
    """Run a node until SIGINT/SIGTERM; call its shutdown() hook before destroying it.

    A node with a `done` future runs until it completes, and its result is the
    exit code. Returns the process exit code: 0 on a clean stop, 1 when the
    node raised.
    """
    # Own handlers, so the context stays valid while shutdown() stops devices and logs.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _raise_stop)
    node = None
    code = 0
    try:
        node = node_factory()
        done = getattr(node, 'done', None)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        # Wake at least every WAKE_S so the signal handlers run even on a quiet graph.
        while rclpy.ok() and (done is None or not done.done()):
            executor.spin_once(timeout_sec=WAKE_S)
        if done is not None and done.done():
            code = int(done.result() or 0)
    except (KeyboardInterrupt, ExternalShutdownException, StopRequested):
        pass
    except Exception as err:  # the error text goes to the log before the exit code
        if node is not None:
            node.get_logger().fatal(f'{type(err).__name__}: {err}')
        else:
            print(f'[FATAL] {type(err).__name__}: {err}', flush=True)
        code = 1
    finally:
        if node is not None:
            hook = getattr(node, 'shutdown', None)
            if hook is not None:
                hook()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
