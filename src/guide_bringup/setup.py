"""Install rules for guide_bringup: its launch files (each node's parameters are its package's)."""

from glob import glob

from setuptools import setup

package_name = 'guide_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=[],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='guide developers',
    maintainer_email='guide-dev@guide-robotics.org',
    description='Launch files of the guide: data collection and guidance, on the robot or in '
                'a simulated world.',
    license='Apache-2.0',
)
