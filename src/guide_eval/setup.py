"""Install rules for guide_eval."""

from setuptools import find_packages, setup

package_name = 'guide_eval'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='guide developers',
    maintainer_email='guide-dev@guide-robotics.org',
    description="The paper's experiment on simulated participants and its statistics.",
    license='Apache-2.0',
    entry_points={'console_scripts': ['user_test = guide_eval.user_test:main']},
)
