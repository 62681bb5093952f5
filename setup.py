"""Install rules of the ament_python package shaped_cmd_ros."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'shaped_cmd_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='shaped_cmd_ros maintainers',
    maintainer_email='maintainers@users.noreply.github.com',
    description='Smooth multi-mode shaped commands for flexible machines, for ROS 2.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'shaper_node = shaped_cmd_ros.entry:shaper_node',
            'plant_node = shaped_cmd_ros.entry:plant_node',
            'design = shaped_cmd_ros.entry:design',
            'demo = shaped_cmd_ros.entry:demo',
            'identify = shaped_cmd_ros.entry:identify',
        ],
    },
)
