"""ament_python build of sea_adrc_ros (colcon build) and plain `pip install .`."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'sea_adrc_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['tests', 'tests.*', 'benchmarks']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), glob('config/*.yaml')),
        (os.path.join('share', PACKAGE, 'config', 'scenarios'), glob('config/scenarios/*.yaml')),
    ],
    # ROS packages are not PyPI names: only setuptools here (requirements.txt has the rest).
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sea_adrc_ros developers',
    maintainer_email='sea-adrc@example.com',
    description='SEA force and position control with active disturbance rejection (ADRC).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sea_sim = sea_adrc_ros.tools.sim:main',
            'plant_node = sea_adrc_ros.nodes.plant_node:main',
            'controller_node = sea_adrc_ros.nodes.controller_node:main',
            'setpoint_node = sea_adrc_ros.nodes.setpoint_node:main',
            'recorder_node = sea_adrc_ros.nodes.recorder_node:main',
            'replay_node = sea_adrc_ros.nodes.replay_node:main',
            'sea_bringup = sea_adrc_ros.tools.bringup:main',
            'sea_replay = sea_adrc_ros.tools.replay_cli:main',
            'sea_bag = sea_adrc_ros.bag.cli:main',
            'sea_report = sea_adrc_ros.tools.report:main',
            'sea_reeval = sea_adrc_ros.tools.reeval:main',
            'sea_demo = sea_adrc_ros.tools.demo:main',
            'sea_analyze = sea_adrc_ros.tools.analyze:main',
            'sea_tune = sea_adrc_ros.tools.tune:main',
            'sea_identify = sea_adrc_ros.tools.identify:main',
        ],
    },
)
