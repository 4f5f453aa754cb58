"""Install mrfdct_ros as an ament_python package (colcon, or pip for the ROS-free parts)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'mrfdct_ros'

# `ros2 run mrfdct_ros <name>` runs lib/mrfdct_ros/<name> (setup.cfg puts scripts there). The
# nodes start through mrfdct_ros.nodes.entry, which takes a Ctrl-C during their imports.
CONSOLE_SCRIPTS = [
    'plant = mrfdct_ros.nodes.entry:plant',
    'driver = mrfdct_ros.nodes.entry:driver',
    'torque_controller = mrfdct_ros.nodes.entry:torque_controller',
    'shift_scheduler = mrfdct_ros.nodes.entry:shift_scheduler',
    'dmdc_identifier = mrfdct_ros.nodes.entry:dmdc_identifier',
    'excitation = mrfdct_ros.nodes.entry:excitation',
    'composed = mrfdct_ros.nodes.entry:composed',
    'mrfdct-identify = mrfdct_ros.cli.identify:main',
    'mrfdct-bag-repair = mrfdct_ros.cli.bag_repair:main',
    'mrfdct-demo = mrfdct_ros.demo.cli:main',
]

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        # not parameter files: specs, scenarios and programs that parameters name
        (f'share/{PACKAGE}/config/data', glob('config/data/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        # The interface definitions travel with the Python package so that the rosbags
        # typestore can be built from them without a ROS install.
        (f'share/{PACKAGE}/msg_defs/msg', glob('msg_defs/msg/*.msg')),
        (f'share/{PACKAGE}/msg_defs/srv', glob('msg_defs/srv/*.srv')),
        (f'share/{PACKAGE}/msg_defs/action', glob('msg_defs/action/*.action')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='mrfdct_ros maintainers',
    maintainer_email='mrfdct@example.com',
    description='DMDc modelling and feedforward-PID torque control of a two-speed MR-fluid DCT.',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
