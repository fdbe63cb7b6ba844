"""Install rules for guide_policy."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_policy'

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
    description='Linear guidance policy, its CMA-ES trainer on the HPPN, and the LSTM baseline.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'train_policy = guide_policy.train_policy:main',
            'policy_controller = guide_policy.policy_controller_node:main',
            'send_goal = guide_policy.send_goal:main',
            'train_baseline = guide_policy.train_baseline:main',
            'guidance_view = guide_policy.guidance_view_node:main',
            'fit_classical = guide_policy.fit_classical:main',
            'adapt_policy = guide_policy.adapt_policy:main',
        ],
    },
)
