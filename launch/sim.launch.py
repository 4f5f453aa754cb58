"""The simulated bench on a ROS 2 Jazzy install: `ros2 launch mrfdct_ros sim.launch.py`.

Plant, sim driver, shift scheduler, torque controller, excitation and identifier in the
/bench namespace, each with its file from share/mrfdct_ros/config (mrfdct_ros.demo.setups).
`plant_profile:=hysteretic` runs the stress profile instead of paper_bench
(docs/plant_calibration.md).
"""

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

from mrfdct_ros.demo.setups import launch_description, sim_setup
from mrfdct_ros.plant.profiles import DEFAULT_PROFILE, PROFILES


def generate_launch_description():
    """Entry point of ros2 launch."""
    profile = DeclareLaunchArgument(
        'plant_profile', default_value=DEFAULT_PROFILE, choices=sorted(PROFILES),
        description='bench physics profile of the plant node')
    return launch_description(sim_setup(LaunchConfiguration('plant_profile')), [profile])
