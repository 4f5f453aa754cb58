"""The simulated bench on a ROS 2 Jazzy install: `ros2 launch mrfdct_ros sim.launch.py`.

Plant, sim driver, shift scheduler, torque controller, excitation and identifier, each with
its parameter file from share/mrfdct_ros/config or `config_dir:=` (mrfdct_ros.demo.setups).
`plant_profile:=hysteretic` runs the stress profile instead of paper_bench
(docs/plant_calibration.md); `--show-args` lists every argument.
"""

from launch.actions import DeclareLaunchArgument

from mrfdct_ros.demo.setups import launch_description, sim_setup
from mrfdct_ros.plant.profiles import DEFAULT_PROFILE, PROFILES


def generate_launch_description():
    """Entry point of ros2 launch."""
    return launch_description(sim_setup, [DeclareLaunchArgument(
        'plant_profile', default_value=DEFAULT_PROFILE, choices=sorted(PROFILES),
        description='bench physics profile of the plant node')])
