"""The simulated world: a simulated participant, or the HPPN virtual human.

guide_bringup's data_collection.launch.py and guidance.launch.py include this file only
when sim:= asks for a simulated world, so the robot's launches need no guide_sim. With
sim:=participant the including file runs the drivers on their simulated devices and this
file adds the simulated person (who also plays the mocap system); with sim:=hppn the
HPPN virtual human plays both the robot and the person.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

ARGUMENTS = [
    ('sim', 'participant', "'participant': a simulated person beside the simulated devices; "
     "'hppn': the HPPN virtual human as robot and person", ['participant', 'hppn']),
    ('participant_index', '0', 'simulated person of the population (sim:=participant)', None),
    ('seed', '0', 'population and noise seed of the simulated world', None),
    ('hppn', 'runs/hppn.pt', 'HPPN checkpoint of the virtual human (sim:=hppn)', None),
    ('vae', 'runs/vae.pt', "the HPPN's VAE, decodes its depth (sim:=hppn)", None),
    ('virtual_depth', 'image', "sim:=hppn depth: 'image' (decoded depth images, as the "
     "camera) or 'latent' (the predicted latent, exact)", ['image', 'latent']),
]


def _config(name):
    return os.path.join(get_package_share_directory('guide_sim'), 'config', f'{name}.yaml')


def _nodes(context):
    args = context.launch_configurations
    if args['sim'] == 'hppn':
        return [Node(package='guide_sim', executable='virtual_human', name='virtual_human',
                     output='screen', parameters=[
                         _config('virtual_human'),
                         {'hppn_checkpoint': args['hppn'], 'vae_checkpoint': args['vae'],
                          'depth_output': args['virtual_depth']}])]
    return [Node(package='guide_sim', executable='participant', name='participant',
                 output='screen', parameters=[
                     _config('participant'),
                     {'seed': int(args['seed']),
                      'participant_index': int(args['participant_index'])}])]


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
