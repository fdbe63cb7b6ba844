"""Data collection: the drivers (or a simulated world), mocap topics, random guidance, a bag.

`ros2 launch guide_bringup data_collection.launch.py bag:=bags/P03 participant_index:=3
episodes:=140` on the robot laptop, with the lab's motion-capture bridge publishing
mocap/robot and mocap/human (geometry_msgs/PoseStamped, frame mocap) beside it; with
`sim:=participant` the simulated devices and person (who also plays the mocap system), with
`sim:=hppn` the HPPN virtual human. The recorder writes every topic of bags/README.md.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    IncludeLaunchDescription,
    OpaqueFunction,
    SetEnvironmentVariable,
)
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch_ros.actions import Node

from guide_bringup import middleware

ARGUMENTS = [
    ('sim', 'none', "'none': the robot's devices (and the lab's mocap bridge); "
     "'participant': simulated devices and a simulated person; 'hppn': the HPPN virtual "
     'human as robot and person', ['none', 'participant', 'hppn']),
    ('bag', 'bags/session', 'bag folder to create (must not exist)', None),
    ('storage', 'mcap', "bag storage: 'mcap' or 'sqlite3'", ['mcap', 'sqlite3']),
    ('participant_index', '0', 'participant index (ids, seeds, the simulated person)', None),
    ('participant_id', '', "participant id in the episode events ('': P<index>)", None),
    ('episodes', '10', 'episodes of random guidance, then the guidance node exits', None),
    ('seed', '0', 'session seed (random guidance, the simulated world)', None),
    ('hppn', 'runs/hppn.pt', 'HPPN checkpoint of the virtual human (sim:=hppn)', None),
    ('vae', 'runs/vae.pt', "the HPPN's VAE, decodes its depth (sim:=hppn)", None),
] + middleware.LAUNCH_ARGUMENTS


WORLD_ARGUMENTS = ('sim', 'seed', 'participant_index', 'hppn', 'vae', 'discovery_range',
                   'static_peers', 'keystore')
"""What world.launch.py (the devices or the simulated world) is given of this file's arguments."""


def _config(package, name):
    return os.path.join(get_package_share_directory(package), 'config', f'{name}.yaml')


def _world(args):
    path = os.path.join(get_package_share_directory('guide_bringup'), 'launch',
                        'world.launch.py')
    return IncludeLaunchDescription(PythonLaunchDescriptionSource(path), launch_arguments=[
        (name, args[name]) for name in WORLD_ARGUMENTS])


def _nodes(context):
    args = context.launch_configurations
    env = [SetEnvironmentVariable(k, v) for k, v in middleware.launch_env(args).items()]
    return env + [_world(args)] + [
        Node(package='guide_collect', executable='bag_recorder', name='bag_recorder',
             output='screen', ros_arguments=middleware.enclave_arguments(args, 'bag_recorder'),
             parameters=[_config('guide_collect', 'bag_recorder'),
                         {'path': args['bag'], 'storage': args['storage']}]),
        Node(package='guide_collect', executable='random_guidance', name='random_guidance',
             output='screen',
             ros_arguments=middleware.enclave_arguments(args, 'random_guidance'), parameters=[
                 _config('guide_collect', 'random_guidance'),
                 {'seed': int(args['seed']), 'participant_index': int(args['participant_index']),
                  'participant_id': args['participant_id'],
                  'episodes': int(args['episodes'])}]),
    ]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
