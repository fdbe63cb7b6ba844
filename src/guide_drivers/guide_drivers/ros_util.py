"""Small rclpy helpers shared by the guide nodes: parameters, QoS, diagnostics, main()."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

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


def spin_node(node_factory, args=None):
    """Run a node until SIGINT/SIGTERM; call its shutdown() hook before destroying it.

    Returns the process exit code: 0 on a clean stop, 1 when the node raised.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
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
