"""The world both launch files start: the robot's devices, or the simulated world of sim.

data_collection.launch.py and guidance.launch.py include it with the world arguments they
declare; alone, `ros2 launch guide_bringup world.launch.py sim:=participant seed:=3` starts
the drivers on their simulated devices and a simulated person, `sim:=hppn` the HPPN virtual
human (robot and person), `sim:=none` the drivers of the robot's devices. A simulated world
comes from guide_sim's sim_world.launch.py, looked up only when sim:= asks for one, so the
robot launches without guide_sim installed.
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
    ('sim', 'none', "'none': the robot's devices; 'participant': simulated devices and a "
     "simulated person; 'hppn': the HPPN virtual human as robot and person",
     ['none', 'participant', 'hppn']),
    ('participant_index', '0', 'simulated person of the population (sim:=participant)', None),
    ('seed', '0', 'population and noise seed of the simulated world', None),
    ('hppn', 'runs/hppn.pt', 'HPPN checkpoint of the virtual human (sim:=hppn)', None),
    ('vae', 'runs/vae.pt', "the HPPN's VAE, decodes its depth (sim:=hppn)", None),
    ('virtual_depth', '', "sim:=hppn depth: 'image' (decoded depth images, as the camera), "
     "'latent' (the predicted latent, exact) or '' (sim_world.launch.py's default)",
     ['', 'image', 'latent']),
] + middleware.LAUNCH_ARGUMENTS
SIM_WORLD_ARGUMENTS = ('sim', 'seed', 'participant_index', 'hppn', 'vae', 'virtual_depth')
"""What guide_sim's sim_world.launch.py is given of this file's arguments (unless empty)."""


def _config(package, name):
    return os.path.join(get_package_share_directory(package), 'config', f'{name}.yaml')


def _sim_world(args):
    path = os.path.join(get_package_share_directory('guide_sim'), 'launch',
                        'sim_world.launch.py')
    return IncludeLaunchDescription(PythonLaunchDescriptionSource(path), launch_arguments=[
        (name, args[name]) for name in SIM_WORLD_ARGUMENTS if args[name]])


def _drivers(args):
    sim = args['sim']
    backend = {} if sim == 'none' else {'backend': 'sim'}
    xtion = dict(backend, seed=int(args['seed'])) if backend else {}
    return [
        Node(package='guide_drivers', executable='stella_b2_driver', name='stella_b2_driver',
             output='screen', ros_arguments=middleware.enclave_arguments(args, 'stella_b2_driver'),
             parameters=[_config('guide_drivers', 'stella_b2_driver'), backend]),
        Node(package='guide_drivers', executable='omega7_spring', name='omega7_spring',
             output='screen', ros_arguments=middleware.enclave_arguments(args, 'omega7_spring'),
             parameters=[_config('guide_drivers', 'omega7_spring'), backend]),
        Node(package='guide_drivers', executable='xtion_depth', name='xtion_depth',
             output='screen', ros_arguments=middleware.enclave_arguments(args, 'xtion_depth'),
             parameters=[_config('guide_drivers', 'xtion_depth'), xtion]),
    ]


def _nodes(context):
    args = context.launch_configurations
    sim = args['sim']
    env = [SetEnvironmentVariable(k, v) for k, v in middleware.launch_env(args).items()]
    if sim == 'hppn':
        return env + [_sim_world(args)]
    return env + _drivers(args) + ([_sim_world(args)] if sim == 'participant' else [])


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
