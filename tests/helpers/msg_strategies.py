"""Hypothesis strategies for the subscribers' messages: what a broken sender can put in them.

Each builds the real ROS Python message (the wheels' generated classes), so a value
the class refuses is never tried and one it takes is: NaN and +-inf in every float
field, huge and subnormal values, empty and huge arrays, images of the wrong
encoding, size, step or data length, zero, negative, duplicated and far-future
stamps, wrong frame ids. Shared by every property test of a subscriber core.
"""

import math
import sys

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
import numpy as np

SETTINGS = {'deadline': None, 'derandomize': True, 'database': None,
            'suppress_health_check': [HealthCheck.too_slow, HealthCheck.data_too_large]}
"""Reproducible in CI (no example database, a fixed order) and no per-example deadline on a
loaded machine; each test adds its own max_examples."""


def fuzz(max_examples, *also_suppress):
    """Return the settings of one property test: SETTINGS with its example budget."""
    options = dict(SETTINGS)
    options['suppress_health_check'] = [*SETTINGS['suppress_health_check'], *also_suppress]
    return settings(max_examples=max_examples, **options)


SPECIAL = (math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, sys.float_info.max,
           -sys.float_info.max, 1e300, -1e300, 5e-324, -5e-324, sys.float_info.min, 1e-310)


def floats(low=-1e3, high=1e3):
    """Any float64: the special values above, anything at all, or an ordinary one."""
    return st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                     st.floats(low, high))


def good_floats(low, high):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def float32s():
    """Any float32 value, NaN and +-inf included (as a Python float)."""
    return st.one_of(st.sampled_from((math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45)),
                     st.floats(width=32), st.floats(-10.0, 10.0, width=32))


@st.composite
def float32_arrays(draw, size):
    """Draw a float32 array of exactly size values (a fixed-size field).

    Ordinary values from a drawn seed and scale, with up to three of them replaced
    by any float32 at all.
    """
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    scale = draw(st.sampled_from((0.0, 1.0, 1e3, 3e38)))
    with np.errstate(over='ignore'):
        values = (rng.standard_normal(size) * scale).astype(np.float32)
    for _ in range(draw(st.integers(0, 3))):
        values[draw(st.integers(0, size - 1))] = draw(float32s())
    return values


INT32 = (-2 ** 31, 2 ** 31 - 1)
UINT32 = (0, 2 ** 32 - 1)
FRAME_IDS = ('', 'base_link', 'odom', 'handle', 'mocap', 'goal_start', 'hppn_episode',
             'map', ' base_link', 'BASE_LINK', '/base_link', 'x' * 10000, 'ünï\u2603')


def frame_ids():
    return st.one_of(st.sampled_from(FRAME_IDS), st.text(max_size=20))


def stamps(now_s=None):
    """Draw a builtin_interfaces/Time: zero, negative, the int32 ends, any; or near now_s."""
    from builtin_interfaces.msg import Time

    ends = st.builds(Time, sec=st.sampled_from((0, -1, *INT32)),
                     nanosec=st.sampled_from((0, 999_999_999, 10 ** 9, UINT32[1])))
    anything = st.builds(Time, sec=st.integers(*INT32), nanosec=st.integers(*UINT32))
    options = [ends, anything]
    if now_s is not None:
        def near(offset_s):
            t = max(0.0, now_s + offset_s)
            return Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)) % 10 ** 9)
        options.append(st.sampled_from((-1e6, -10.0, -0.3, 0.0, 0.05, 0.2, 5.0, 1e6))
                       .map(near))
    return st.one_of(*options)


def headers(now_s=None):
    from std_msgs.msg import Header

    return st.builds(Header, stamp=stamps(now_s), frame_id=frame_ids())


def wheel_commands(wheels=None, stop=None, now_s=None):
    from guide_msgs.msg import WheelCommand

    wheels = floats(-30.0, 30.0) if wheels is None else wheels
    if stop is None:
        stop = st.one_of(floats(-2.0, 2.0), st.sampled_from((0.0, 0.5, 0.50001, 1.0)))
    return st.builds(WheelCommand, header=headers(now_s), left_wheel_radps=wheels,
                     right_wheel_radps=wheels, stop_degree=stop)


def vector3s(values=None):
    from geometry_msgs.msg import Vector3

    values = floats(-100.0, 100.0) if values is None else values
    return st.builds(Vector3, x=values, y=values, z=values)


def wrenches(values=None):
    from geometry_msgs.msg import Wrench, WrenchStamped

    wrench = st.builds(Wrench, force=vector3s(values), torque=vector3s(values))
    return st.builds(WrenchStamped, header=headers(), wrench=wrench)


def quaternions():
    """Draw unit, zero, unnormalised and non-finite quaternions."""
    from geometry_msgs.msg import Quaternion

    yaw = st.floats(-10.0, 10.0).map(lambda t: Quaternion(z=math.sin(t / 2), w=math.cos(t / 2)))
    return st.one_of(yaw, st.builds(Quaternion, x=floats(-2, 2), y=floats(-2, 2),
                                    z=floats(-2, 2), w=floats(-2, 2)))


def poses(values=None):
    from geometry_msgs.msg import Point, Pose

    values = floats(-10.0, 10.0) if values is None else values
    return st.builds(Pose, position=st.builds(Point, x=values, y=values, z=values),
                     orientation=quaternions())


def poses_stamped(values=None):
    from geometry_msgs.msg import PoseStamped

    return st.builds(PoseStamped, header=headers(), pose=poses(values))


def odometries(values=None):
    from geometry_msgs.msg import PoseWithCovariance, Twist, TwistWithCovariance
    from nav_msgs.msg import Odometry

    return st.builds(Odometry, header=headers(), child_frame_id=frame_ids(),
                     pose=st.builds(PoseWithCovariance, pose=poses(values)),
                     twist=st.builds(TwistWithCovariance,
                                     twist=st.builds(Twist, linear=vector3s(values),
                                                     angular=vector3s(values))))


def episode_events(now_s=None):
    from guide_msgs.msg import EpisodeEvent

    return st.builds(EpisodeEvent, header=headers(now_s), event=st.integers(0, 255),
                     episode_id=st.integers(*UINT32), participant_id=st.text(max_size=8),
                     goal_path_id=st.text(max_size=8), reason=st.text(max_size=8))


def hppn_states(now_s=None, values=None):
    from guide_msgs.msg import HppnState

    values = floats(-10.0, 10.0) if values is None else values
    return st.builds(HppnState, header=headers(now_s), step=st.integers(*UINT32),
                     hidden=float32_arrays(144), human_x_m=values, human_y_m=values,
                     human_theta_rad=values, robot_x_m=values, robot_y_m=values,
                     robot_theta_rad=values, depth_stale=st.booleans(),
                     force_stale=st.booleans(), action_stale=st.booleans())


def human_responses(now_s=None, values=None):
    from guide_msgs.msg import HumanResponse

    values = floats(-50.0, 50.0) if values is None else values
    return st.builds(HumanResponse, header=headers(now_s), force_x_n=values,
                     force_y_n=values, depth_latent=float32_arrays(16),
                     depth_stale=st.booleans(), force_stale=st.booleans())


def paths(max_points=300, values=None):
    """Draw a nav_msgs/Path: empty, one point, or up to max_points of any values."""
    from geometry_msgs.msg import Point, Pose, PoseStamped
    from nav_msgs.msg import Path

    values = floats(-10.0, 10.0) if values is None else values
    point = st.builds(lambda x, y: PoseStamped(pose=Pose(position=Point(x=x, y=y))),
                      values, values)
    return st.builds(Path, header=headers(), poses=st.lists(point, max_size=max_points))


ENCODINGS = ('16UC1', '16UC1', '8UC1', '32FC1', 'mono16', 'rgb8', '', '16uc1', '16UC1 ')


@st.composite
def images(draw, height=480, width=640):
    """Draw a sensor_msgs/Image meant as height x width 16UC1: right, or wrong in one or more ways.

    The data is zeros or a pattern of the drawn length (drawing 600 kB byte by byte
    would be slow and find nothing more).
    """
    from sensor_msgs.msg import Image

    h = draw(st.sampled_from((height, height, 0, 1, width, height // 2, height + 1, 2 ** 31)))
    w = draw(st.sampled_from((width, width, 0, 1, height, width // 2, width - 1)))
    step = draw(st.sampled_from((2 * w, 2 * w, w, 2 * w + 2, 0, UINT32[1])))
    size = h * step if h * step <= 4 * height * width else 0
    length = draw(st.sampled_from((size, size, 0, max(size - 1, 0), size + 2, 2 * height * width
                                   + 1)))
    pattern = draw(st.sampled_from(('zeros', 'ramp', 'max')))
    if pattern == 'zeros':
        data = bytes(length)
    elif pattern == 'max':
        data = b'\xff' * length
    else:
        data = (np.arange(length, dtype=np.uint32) % 251).astype(np.uint8).tobytes()
    return Image(header=draw(headers()), height=h, width=w, encoding=draw(
        st.sampled_from(ENCODINGS)), is_bigendian=draw(st.sampled_from((0, 0, 1, 255))),
        step=step, data=data)


def good_image(height=480, width=640):
    """Return the image a working camera sends: height x width little-endian 16UC1 in mm."""
    from sensor_msgs.msg import Image

    depth = (np.arange(height * width, dtype='<u2') % 4000).reshape(height, width)
    return Image(height=height, width=width, encoding='16UC1', is_bigendian=0,
                 step=2 * width, data=depth.tobytes())


def finite(*values) -> bool:
    """Return whether every value (scalars and arrays) is finite."""
    return all(np.all(np.isfinite(np.asarray(v, dtype=np.float64))) for v in values)
