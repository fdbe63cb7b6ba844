"""The world both launch files start: the robot's devices, or the simulated world of sim.

data_collection.launch.py and guidance.launch.py include it with their own arguments; alone,
`ros2 launch guide_bringup world.launch.py sim:=participant seed:=3` starts the simulated
devices and person, `sim:=hppn` the HPPN virtual human (robot and person), and `sim:=none`
the drivers of the robot's devices.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

ARGUMENTS = [
    ('sim', 'none', "'none': the robot's devices; 'participant': simulated devices and a "
     "simulated person; 'hppn': the HPPN virtual human as robot and person",
     ['none', 'participant', 'hppn']),
    ('participant_index', '0', 'simulated person of the population (sim:=participant)', None),
    ('seed', '0', 'population and noise seed of the simulated world', None),
    ('hppn', 'runs/hppn.pt', 'HPPN checkpoint of the virtual human (sim:=hppn)', None),
    ('vae', 'runs/vae.pt', "the HPPN's VAE, decodes its depth (sim:=hppn)", None),
    ('virtual_depth', '', "sim:=hppn depth: 'image' (decoded depth images, as the camera), "
     "'latent' (the predicted latent, exact) or '' (virtual_human.yaml's depth_output)",
     ['', 'image', 'latent']),
]


def _config(package, name):
    return os.path.join(get_package_share_directory(package), 'config', f'{name}.yaml')


def world_nodes(args):
    """Return the nodes of the robot's devices, or of the simulated world chosen by sim."""
    sim = args['sim']
    if sim == 'hppn':
        overrides = {'hppn_checkpoint': args['hppn'], 'vae_checkpoint': args['vae']}
        if args['virtual_depth']:
            overrides['depth_output'] = args['virtual_depth']
        return [Node(package='guide_sim', executable='virtual_human', name='virtual_human',
                     output='screen', parameters=[
                         _config('guide_bringup', 'virtual_human'), overrides])]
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
    return world_nodes(context.launch_configurations)


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
