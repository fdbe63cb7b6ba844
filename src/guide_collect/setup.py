"""Install rules for guide_collect."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_collect'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='guide developers',
    maintainer_email='guide-dev@guide-robotics.org',
    description='The data-collection protocol the robot runs: random guidance and the session '
                'recorder.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'random_guidance = guide_collect.random_guidance_node:main',
            'bag_recorder = guide_collect.bag_recorder_node:main',
        ],
    },
)
