"""Small rclpy helpers shared by the guide nodes.

Parameters, QoS, diagnostics, message classes by type name, main().
"""

import contextlib
import math
import signal
import sys
import types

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
import yaml

from guide_common import params

COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
"""Commands, forces, events: reliable, keep last 10."""
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The latest of a rarely published topic (the placed goal): a viewer that joins late gets it."""
SENSOR_QOS = qos_profile_sensor_data
"""Depth images: best effort, keep last 5."""

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def declare(node, name, default, description):
    """Declare a parameter with its description; return its value."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description))
    return node.get_parameter(name).value


BUILT_IN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters rclpy declares on every node itself."""


def declare_parameters(node, parameters, cross_checks=()):
    """Declare a node's parameters (guide_common.params.Param) and check them all at once.

    Each is declared read-only (the nodes read their parameters once, at start) with
    dynamic typing, so a wrong type reaches the check and gets its one line rather than
    rclpy's exception: an integer given for a float is taken, 'abc' for a number is
    refused. A parameter given (file or -p) that the node does not declare is refused
    too, as a likely typo. Returns a SimpleNamespace of the checked values; raises
    params.ParameterError, one line, before the node opens anything.
    """
    values = {}
    for p in parameters:
        node.declare_parameter(p.name, p.default, ParameterDescriptor(
            description=p.description, additional_constraints=p.allowed, read_only=True,
            dynamic_typing=True))
        values[p.name] = node.get_parameter(p.name).value
    given = getattr(node, '_parameter_overrides', {})
    unknown = set(given) - {p.name for p in parameters} - set(BUILT_IN_PARAMETERS)
    return types.SimpleNamespace(**params.check(node.get_name(), parameters, values,
                                                cross_checks, unknown))


def check_params_files(argv):
    """Read every --params-file of argv as YAML; return a one-line problem or None.

    rcl's own parser would fail inside rclpy.init with a multi-line error; this says
    which file and why in one line before rcl sees it.
    """
    argv = list(argv)
    if '--ros-args' not in argv:
        return None
    for flag, path in zip(argv, argv[1:]):
        if flag != '--params-file':
            continue
        try:
            with open(path) as f:
                content = yaml.safe_load(f)
        except (OSError, yaml.YAMLError) as err:
            return f'cannot read parameter file {path}: ' + ' '.join(str(err).split())
        if not isinstance(content, dict) or not all(
                isinstance(v, dict) and isinstance(v.get('ros__parameters'), dict)
                for v in content.values()):
            return (f'parameter file {path} is not a map of node names to '
                    f'{{ros__parameters: {{name: value}}}}')
    return None


def message_class(msgtype: str):
    """Return the rclpy message class of a type name such as 'guide_msgs/msg/WheelCommand'."""
    package, _, name = msgtype.split('/')
    module = __import__(f'{package}.msg', fromlist=[name])
    return getattr(module, name)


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


class _Signals:
    """spin_node's SIGINT/SIGTERM handling.

    The first signal raises StopRequested in the main thread (at once, or at the end of a
    deferred_stop() block), which leaves spin. Once a stop was requested or the shutdown
    has begun, every further signal is logged and ignored: a second Ctrl-C, or a
    supervisor's SIGTERM after its SIGINT, must not raise inside the shutdown hook
    (that would skip the base's stop or the bag's close).
    """

    def __init__(self, name='node'):
        self.name = name
        self.stopping = False
        self._defer = 0
        self._pending = None

    def install(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        name = signal.Signals(signum).name
        if self.stopping or self._pending is not None:
            print(f'[WARN] {self.name}: {name} during shutdown ignored; the shutdown '
                  f'completes', file=sys.stderr, flush=True)
            return
        if self._defer:
            self._pending = name
            return
        self.stopping = True
        raise StopRequested(name)

    def begin_shutdown(self):
        self.stopping = True

    @contextlib.contextmanager
    def deferred(self):
        self._defer += 1
        try:
            yield
        finally:
            self._defer -= 1
            if not self._defer and self._pending is not None and not self.stopping:
                self.stopping = True
                raise StopRequested(self._pending)


_signals = None


@contextlib.contextmanager
def deferred_stop():
    """Run a block that a SIGINT/SIGTERM must not cut in half (a bag write, a serial frame).

    Under spin_node a stop signal that arrives inside the block is raised at its end.
    """
    if _signals is None:
        yield
    else:
        with _signals.deferred():
            yield


def spin_node(node_factory, args=None, name=None):
    """Run a node until SIGINT/SIGTERM; call its shutdown() hook before destroying it.

    A node with a `done` future runs until it completes, and its result is the
    exit code. Returns the process exit code: 0 on a clean stop, 1 when the
    node (or its shutdown hook) raised. Signals after the first are logged and
    ignored, so the shutdown hook always runs to its end.
    """
    global _signals
    problem = check_params_files(sys.argv if args is None else args)
    if problem is not None:
        print(f'[FATAL] ParameterError: {problem}', flush=True)
        return 1
    # Own handlers, so the context stays valid while shutdown() stops devices and logs.
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # malformed --ros-args: one line, not a traceback
        print(f'[FATAL] {type(err).__name__}: ' + ' '.join(str(err).split()), flush=True)
        return 1
    signals = _signals = _Signals(name or getattr(node_factory, '__name__', 'node'))
    signals.install()
    node = None
    code = 0
    try:
        try:
            node = node_factory()
            signals.name = node.get_name()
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
            signals.begin_shutdown()
            _fatal(node, err)
            code = 1
    except StopRequested:  # the first signal came while an error was being logged
        pass
    finally:
        signals.begin_shutdown()
        if node is not None:
            try:
                hook = getattr(node, 'shutdown', None)
                if hook is not None:
                    hook()
            except Exception as err:
                _fatal(node, err, 'shutdown: ')
                code = 1
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return code


def _fatal(node, err, prefix=''):
    text = f'{prefix}{type(err).__name__}: {err}'
    if node is not None:
        node.get_logger().fatal(text)
    else:
        print(f'[FATAL] {text}', flush=True)
