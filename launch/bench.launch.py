"""The real bench on a ROS 2 Jazzy install: `ros2 launch mrfdct_ros bench.launch.py`.

The driver on its udp backend (bench address and ports in config/driver.yaml), shift
scheduler, torque controller, excitation and identifier in /bench; no plant.
"""

from mrfdct_ros.demo.setups import bench_setup, launch_description


def generate_launch_description():
    """Entry point of ros2 launch."""
    return launch_description(bench_setup())
