"""Closed loop of the controller logic and the bench physics in one process (no DDS).

For tuning, tests of the logic and quick figures; the node graph runs the same pieces over
DDS. The loop over samples is inherent: each command depends on the last measurement.
"""

from __future__ import annotations

import numpy as np

from mrfdct_ros.control.torque_control import Reference, TorqueControlCore
from mrfdct_ros.plant import BenchPlant

__all__ = ['run_closed_loop']


def run_closed_loop(plant: BenchPlant, core: TorqueControlCore, gear: int, torque, rate,
                    accel) -> dict[str, np.ndarray]:
    """Track a total torque reference in one gear; returns the traces."""
    n = len(torque)
    dt = plant.params.sample_time_s
    measured = np.empty(n)
    commands = np.empty((n, 2))
    for k in range(n):
        _, measured[k], _ = plant.sample()
        step = core.step(k * dt, Reference(gear, (torque[k], rate[k], accel[k])), measured[k])
        commands[k] = step.commands
        plant.advance(step.commands)
    return {'reference_nm': np.asarray(torque), 'measured_nm': measured, 'commands_a': commands}
