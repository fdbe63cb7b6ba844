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
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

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
]


def _config(package, name):
    return os.path.join(get_package_share_directory(package), 'config', f'{name}.yaml')


def _world(args):
    sim = args['sim']
    if sim == 'hppn':
        return [Node(package='guide_sim', executable='virtual_human', name='virtual_human',
                     output='screen', parameters=[
                         _config('guide_sim', 'virtual_human'),
                         {'hppn_checkpoint': args['hppn'], 'vae_checkpoint': args['vae']}])]
    backend = {} if sim == 'none' else {'backend': 'sim'}
    xtion = dict(backend, seed=int(args['seed'])) if backend else {}
    nodes = [
        Node(package='guide_drivers', executable='stella_b2_driver', name='stella_b2_driver',
             output='screen',
             parameters=[_config('guide_drivers', 'stella_b2_driver'), backend]),
        Node(package='guide_drivers', executable='omega7_spring', name='omega7_spring',
             output='screen', parameters=[_config('guide_drivers', 'omega7_spring'), backend]),
        Node(package='guide_drivers', executable='xtion_depth', name='xtion_depth',
             output='screen', parameters=[_config('guide_drivers', 'xtion_depth'), xtion]),
    ]
    if sim == 'participant':
        nodes.append(Node(package='guide_sim', executable='participant', name='participant',
                          output='screen', parameters=[
                              _config('guide_sim', 'participant'),
                              {'seed': int(args['seed']),
                               'participant_index': int(args['participant_index'])}]))
    return nodes


def _nodes(context):
    args = context.launch_configurations
    return _world(args) + [
        Node(package='guide_sim', executable='bag_recorder', name='bag_recorder',
             output='screen', parameters=[_config('guide_sim', 'bag_recorder'),
                                          {'path': args['bag'], 'storage': args['storage']}]),
        Node(package='guide_sim', executable='random_guidance', name='random_guidance',
             output='screen', parameters=[
                 _config('guide_sim', 'random_guidance'),
                 {'seed': int(args['seed']), 'participant_index': int(args['participant_index']),
                  'participant_id': args['participant_id'],
                  'episodes': int(args['episodes'])}]),
    ]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
