"""Install rules for guide_sim."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='guide developers',
    maintainer_email='guide-dev@guide-robotics.org',
    description='The simulated world: participants, offline collection, the live session, '
                'the virtual human (no policy: guide_eval tests the policies on it).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'collect = guide_sim.collect:main',
            'participant = guide_sim.participant_node:main',
            'live_session = guide_sim.live_session:main',
            'virtual_human = guide_sim.virtual_human_node:main',

        ],
    },
)
