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
