"""The simulated MRFDCT bench: physics, parameters and named profiles (no ROS)."""

from mrfdct_ros.plant.params import ParameterError, PlantParams
from mrfdct_ros.plant.physics import TRUTH_FIELDS, BenchPlant, PlantTrace
from mrfdct_ros.plant.profiles import DEFAULT_PROFILE, PROFILES, PlantProfile, plant_profile

__all__ = ['DEFAULT_PROFILE', 'PROFILES', 'TRUTH_FIELDS', 'BenchPlant', 'ParameterError',
           'PlantParams', 'PlantProfile', 'PlantTrace', 'plant_profile']
