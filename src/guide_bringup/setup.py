"""Install rules for guide_bringup: launch files, the Fast DDS profile, the middleware helpers.

Each node's parameters are its own package's; config/ holds only the middleware's profile.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.xml')),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='guide developers',
    maintainer_email='guide-dev@guide-robotics.org',
    description='Launch files of the guide: data collection and guidance, on the robot or in '
                'a simulated world.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'depth_probe = guide_bringup.depth_probe:main',
            'make_keystore = guide_bringup.keystore:main',
        ],
    },
)
