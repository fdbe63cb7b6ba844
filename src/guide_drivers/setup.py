"""Install rules for guide_drivers."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_drivers'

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
    description='Drivers of the guide robot: Stella B2 wheels, Omega.7 spring, Xtion depth.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'stella_b2_driver = guide_drivers.stella_b2_node:main',
            'omega7_spring = guide_drivers.omega7_node:main',
            'xtion_depth = guide_drivers.xtion_node:main',
            'sim_b2_controller = guide_drivers.stella_b2.sim_controller:main',
        ],
    },
)
