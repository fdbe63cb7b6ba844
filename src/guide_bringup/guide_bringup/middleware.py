"""The middleware environment every guide process runs in: Fast DDS profile and discovery range.

The launch files set it for the nodes they start; tests and benches that start the camera
take the same dict (middleware_env), so the robot's transport is the one they test.
docs/topic-graph.md ("Middleware") says why each value; docs/safety.md why discovery is
limited.
"""

import os

from ament_index_python.packages import get_package_share_directory

PROFILE_FILE = 'fastdds_profiles.xml'
DISCOVERY_RANGES = ('LOCALHOST', 'SUBNET')
"""LOCALHOST: the laptop's own processes only (the default); SUBNET: multicast discovery on the
lab network. Either reaches the machines named in ROS_STATIC_PEERS."""
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
"""Fast DDS 2.14 (Jazzy) reads the first; Fast DDS 3 (Kilted on) the second."""


def profile_path():
    """Return the installed Fast DDS XML profile (share/guide_bringup/config)."""
    return os.path.join(get_package_share_directory('guide_bringup'), 'config', PROFILE_FILE)


def static_peers(text):
    """Return ROS_STATIC_PEERS's ';'-separated host list from text (',', ';' or spaces)."""
    return ';'.join(p for p in text.replace(',', ';').replace(' ', ';').split(';') if p)


def middleware_env(discovery_range='LOCALHOST', peers='', profile=True):
    """Return the environment variables of a guide process, as {name: value}.

    profile=False leaves Fast DDS on its defaults (what the bench compares against); the
    discovery variables are set either way.
    """
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f'discovery range {discovery_range!r}: one of {DISCOVERY_RANGES}')
    env = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
           'ROS_AUTOMATIC_DISCOVERY_RANGE': discovery_range,
           'ROS_STATIC_PEERS': static_peers(peers)}
    if profile:
        env.update({name: profile_path() for name in PROFILE_VARIABLES})
    return env


def without_profile(environ):
    """Return environ without the Fast DDS profile variables (Fast DDS runs its defaults)."""
    return {k: v for k, v in environ.items() if k not in PROFILE_VARIABLES}


ENCLAVE_PREFIX = '/guide/'
LAUNCH_ARGUMENTS = [
    ('discovery_range', 'LOCALHOST', "ROS_AUTOMATIC_DISCOVERY_RANGE: 'LOCALHOST' (this laptop's "
     "processes only) or 'SUBNET' (multicast discovery on the lab network)",
     list(DISCOVERY_RANGES)),
    ('static_peers', '', "ROS_STATIC_PEERS: hosts to discover beyond the range, ';'-separated "
     "(the lab's motion-capture bridge machine)", None),
    ('keystore', '', "SROS2 keystore (README, robot section): '' runs without DDS security; a "
     'path enforces it, each node in its enclave /guide/<node> (sim:=none only)', None),
]
"""The middleware's launch arguments, declared by each of guide_bringup's launch files."""


def enclave(node_name):
    """Return the SROS2 enclave of a node: /guide/<node name>."""
    return ENCLAVE_PREFIX + node_name


def launch_env(args):
    """Return the environment a launch file sets from its resolved launch arguments.

    The discovery range and peers, the Fast DDS profile, and DDS security: with a keystore,
    ROS_SECURITY_ENABLE=true and ROS_SECURITY_STRATEGY=Enforce (a node whose enclave has no
    valid files does not start); without one ROS_SECURITY_ENABLE=false, so a variable left in
    the operator's shell cannot half-enable it.
    """
    env = middleware_env(args['discovery_range'], args['static_peers'])
    keystore = args['keystore']
    if keystore and args.get('sim', 'none') != 'none':
        raise ValueError('keystore:= secures the robot (sim:=none); the simulated world runs '
                         "nodes outside the keystore's enclaves")
    env['ROS_SECURITY_ENABLE'] = 'true' if keystore else 'false'
    if keystore:
        env.update({'ROS_SECURITY_KEYSTORE': os.path.abspath(keystore),
                    'ROS_SECURITY_STRATEGY': 'Enforce'})
    return env


def enclave_arguments(args, node_name):
    """Return the node's --ros-args for its enclave when the launch runs with a keystore."""
    return ['--enclave', enclave(node_name)] if args['keystore'] else []
