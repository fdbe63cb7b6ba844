"""Guidance: the drivers (or a simulated world), hppn_node and policy_controller.

`ros2 launch guide_bringup guidance.launch.py policy:=runs/policy_g_only/policy.pt
hppn:=runs/hppn.pt vae:=runs/vae.pt goal:=curve1` on the robot laptop; add
`sim:=participant` (simulated devices and a simulated person) or `sim:=hppn`
(the HPPN virtual human plays the robot and the person) to run without the
robot. With goal:= empty the controller waits for a goal on goal_path
(`ros2 run guide_policy send_goal curve1`). view:=true adds guidance_view, what
the RViz configuration and the Foxglove layout of guide_bringup show
(`rviz2 -d $(ros2 pkg prefix guide_bringup)/share/guide_bringup/rviz/guidance.rviz`).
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
    ('policy', 'runs/policy_g_only/policy.pt',
     'policy checkpoint (linear G Only, G + H, or the baseline)', None),
    ('hppn', 'runs/hppn.pt', 'HPPN checkpoint the policy was trained with', None),
    ('vae', 'runs/vae.pt', "the HPPN's VAE checkpoint", None),
    ('goal', '', "goal to send once running: one of the seven user-test paths ('': none, "
     'send one with send_goal)', None),
    ('participant_index', '0', 'simulated person of the population (sim:=participant)', None),
    ('seed', '0', 'population and noise seed of the simulated world', None),
    ('virtual_depth', 'image', "sim:=hppn depth: 'image' (decoded depth images, as the "
     "camera) or 'latent' (the predicted latent, exact)", ['image', 'latent']),
    ('view', 'false', "'true': also guidance_view (poses and markers for RViz and Foxglove)",
     ['true', 'false']),
] + middleware.LAUNCH_ARGUMENTS


WORLD_ARGUMENTS = ('sim', 'seed', 'participant_index', 'hppn', 'vae', 'virtual_depth',
                   'discovery_range', 'static_peers', 'keystore')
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
    latent = args['sim'] == 'hppn' and args['virtual_depth'] == 'latent'
    env = [SetEnvironmentVariable(k, v) for k, v in middleware.launch_env(args).items()]
    nodes = env + [_world(args)] + [
        Node(package='guide_hppn', executable='hppn_node', name='hppn_node', output='screen',
             ros_arguments=middleware.enclave_arguments(args, 'hppn_node'),
             parameters=[_config('guide_hppn', 'hppn_node'),
                         {'hppn_checkpoint': args['hppn'], 'vae_checkpoint': args['vae'],
                          'depth_latent_topic': 'sim/depth_latent' if latent else ''}]),
        Node(package='guide_policy', executable='policy_controller', name='policy_controller',
             output='screen',
             ros_arguments=middleware.enclave_arguments(args, 'policy_controller'), parameters=[
                 _config('guide_policy', 'policy_controller'),
                 {'policy_checkpoint': args['policy'], 'hppn_checkpoint': args['hppn'],
                  'goal_path_id': args['goal']}]),
    ]
    if args['view'] == 'true':
        nodes.append(Node(package='guide_policy', executable='guidance_view',
                          name='guidance_view', output='screen',
                          ros_arguments=middleware.enclave_arguments(args, 'guidance_view'),
                          parameters=[_config('guide_policy', 'guidance_view')]))
    if args['goal']:
        nodes.append(Node(package='guide_policy', executable='send_goal', name='send_goal',
                          output='screen', arguments=[args['goal']],
                          ros_arguments=middleware.enclave_arguments(args, 'send_goal')))
    return nodes


def generate_launch_description():
    declared = [DeclareLaunchArgument(name, default_value=default, description=text,
                                      **({'choices': choices} if choices else {}))
                for name, default, text, choices in ARGUMENTS]
    return LaunchDescription(declared + [OpaqueFunction(function=_nodes)])
