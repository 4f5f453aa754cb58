"""The real bench on a ROS 2 Jazzy install: `ros2 launch mrfdct_ros bench.launch.py`.

The driver on its udp backend, shift scheduler, torque controller, excitation and identifier;
no plant. The bench controller's address and ports come from config/driver.yaml unless given
here (`bench_address:=192.168.10.5 bench_port:=5005`); `--show-args` lists every argument.
"""

from launch.actions import DeclareLaunchArgument

from mrfdct_ros.demo.setups import bench_setup, launch_description


def generate_launch_description():
    """Entry point of ros2 launch."""
    return launch_description(bench_setup, [
        DeclareLaunchArgument('bench_address', default_value='',
                              description="the bench controller's IP address; empty: "
                                          "config/driver.yaml's"),
        DeclareLaunchArgument('bench_port', default_value='',
                              description="the bench controller's UDP port; empty: "
                                          "config/driver.yaml's"),
        DeclareLaunchArgument('local_address', default_value='',
                              description="this host's address on the bench network; empty: "
                                          "config/driver.yaml's"),
        DeclareLaunchArgument('local_port', default_value='',
                              description="this host's UDP port; empty: config/driver.yaml's"),
    ])
