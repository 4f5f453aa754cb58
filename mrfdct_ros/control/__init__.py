"""Torque control and shifting (no ROS): PID, inverse-model feedforward, references, shifts."""

from mrfdct_ros.control.feedforward import InverseFeedforward, check_inverse_model
from mrfdct_ros.control.pid import PidController, PidGains, PidOutput
from mrfdct_ros.control.torque_control import (
    MODES,
    ControllerConfig,
    ControlStep,
    Reference,
    TorqueControlCore,
)

__all__ = ['MODES', 'ControlStep', 'ControllerConfig', 'InverseFeedforward', 'PidController',
           'PidGains', 'PidOutput', 'Reference', 'TorqueControlCore', 'check_inverse_model']
