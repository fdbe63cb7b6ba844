"""Install rules for guide_hppn."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'guide_hppn'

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
    description='Depth VAE and human path prediction network (HPPN): training and inference.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'train_vae = guide_hppn.train_vae:main',
            'train_hppn = guide_hppn.train_hppn:main',
            'evaluate_hppn = guide_hppn.evaluate:main',
            'hppn_node = guide_hppn.hppn_node:main',
            'adapt_hppn = guide_hppn.adapt_hppn:main',

        ],
    },
)
