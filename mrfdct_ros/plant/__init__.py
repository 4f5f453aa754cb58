"""The simulated MRFDCT bench: physics and parameters (no ROS)."""

from mrfdct_ros.plant.params import ParameterError, PlantParams
from mrfdct_ros.plant.physics import TRUTH_FIELDS, BenchPlant, PlantTrace

__all__ = ['TRUTH_FIELDS', 'BenchPlant', 'ParameterError', 'PlantParams', 'PlantTrace']
