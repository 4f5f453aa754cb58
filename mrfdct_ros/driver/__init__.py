"""Current/torque driver logic: safety supervisor and the bench UDP protocol (no ROS)."""

from mrfdct_ros.driver.estop_watch import LatchedEstopWatch
from mrfdct_ros.driver.safety import SafetyConfig, SafetySupervisor, Status

__all__ = ['LatchedEstopWatch', 'SafetyConfig', 'SafetySupervisor', 'Status']
