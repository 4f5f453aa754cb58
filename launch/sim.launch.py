"""The simulated bench on a ROS 2 Jazzy install: `ros2 launch mrfdct_ros sim.launch.py`.

Plant, sim driver, shift scheduler, torque controller, excitation and identifier in the
/bench namespace, each with its file from share/mrfdct_ros/config (mrfdct_ros.demo.setups).
"""

from mrfdct_ros.demo.setups import launch_description, sim_setup


def generate_launch_description():
    """Entry point of ros2 launch."""
    return launch_description(sim_setup())
