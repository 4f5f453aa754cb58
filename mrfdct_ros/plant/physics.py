"""The locked MRFDCT bench: two MR clutches, planetary gearset, torque and current sensors.

Per clutch and step (dt): command clipped to [0, i_max]; coil driver as a first-order lag
whose slew is bounded by the supply (unipolar: decay through the freewheel voltage); eddy /
fluid lag on the magnetising current x; rate-dependent modified Bouc-Wen hysteresis h on x,
solved exactly over each step, h <- h_inf + (h - h_inf) exp(-kappa dx); field
H = H_sat tanh(max(x - h, 0) / i_H); Carlson's yield stress
tau_y = 271.7 kPa phi^1.5239 tanh(6.33e-6 H); clutch torque
T_j = tanh(w / w_eps) (K_j tau_y + T_d0) + c_v w. Locked output: T = eta (1 + k) T_1 + T_2.
The torque sensor adds its shaft mode (exact zero-order-hold discretisation), one sample of
delay, noise, range clipping and quantisation; the current sensors add noise and quantisation.

The two recursions that cannot be vectorised (slew-limited coil current, hysteresis) are one
step on plain floats (plant/kernels.py): the node steps that; simulate() runs the same
functions compiled with numba over whole sequences (plant/batch.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from mrfdct_ros.plant import kernels
from mrfdct_ros.plant.params import PlantParams

__all__ = ['BenchPlant', 'PlantTrace', 'TRUTH_FIELDS']

CARLSON_PA = 271.7e3
CARLSON_EXPONENT = 1.5239
CARLSON_FIELD = kernels.CARLSON_FIELD

# State vector: coil currents (2), magnetising currents (2), hysteresis (2), sensor mode (2),
# delayed sensor reading (1).
_Z, _DELAY = 6, 8  # where reset() settles the sensor
_STATE_SIZE = 9
# Output row: measured i1, i2, torque; then the ground truth.
TRUTH_FIELDS = ('clutch1_coil_current_a', 'clutch2_coil_current_a',
                'clutch1_magnetising_current_a', 'clutch2_magnetising_current_a',
                'clutch1_hysteresis_a', 'clutch2_hysteresis_a',
                'clutch1_torque_nm', 'clutch2_torque_nm', 'output_torque_nm')
_OUT_SIZE = 3 + len(TRUTH_FIELDS)
_NOISE_BLOCK_ROWS = 256


def _pack(p: PlantParams) -> tuple[float, ...]:
    tau_y_max = CARLSON_PA * p.volume_fraction**CARLSON_EXPONENT * np.tanh(
        CARLSON_FIELD * p.field_saturation_a_m)
    slip = np.tanh(p.slip_speed_rad_s / p.slip_smoothing_rad_s)
    drag = slip * p.drag_nm + p.viscous_nm_s * p.slip_speed_rad_s
    dt = p.sample_time_s
    return tuple(float(v) for v in [
        dt, p.i_max_a, 1 - np.exp(-dt / p.driver_time_constant_s),
        p.supply_voltage_v * dt / p.coil_inductance_h,
        p.freewheel_voltage_v * dt / p.coil_inductance_h,
        p.coil_resistance_ohm * dt / p.coil_inductance_h,
        1 - np.exp(-dt / p.magnetising_time_constant_s),
        p.bouc_wen_a, p.bouc_wen_beta_per_a, p.bouc_wen_gamma_per_a,
        p.rate_dependence, p.rate_reference_a_s,
        p.field_saturation_a_m, p.field_current_scale_a,
        CARLSON_PA * p.volume_fraction**CARLSON_EXPONENT,
        slip * p.clutch1_capacity_nm / tau_y_max, slip * p.clutch2_capacity_nm / tau_y_max,
        drag, p.gear1_ratio,
        p.torque_range_nm, 2 * p.torque_range_nm / 2**p.torque_bits, p.current_lsb_a,
        p.torque_noise_nm, p.current_noise_a,
    ])


@dataclass
class PlantTrace:
    """Batch simulation result: measured samples and ground truth, one row per step."""

    measured_current_a: np.ndarray   # N x 2
    measured_torque_nm: np.ndarray   # N
    truth: dict[str, np.ndarray]     # TRUTH_FIELDS -> N


class BenchPlant:
    """The simulated bench. step() for the node, simulate() for whole input sequences."""

    def __init__(self, params: PlantParams | None = None, seed: int = 0):
        """Build the bench at rest (zero currents) with its own random stream."""
        self.params = params or PlantParams()
        self.seed = seed
        self._packed = _pack(self.params)
        wn, zeta, dt = (self.params.sensor_natural_frequency_rad_s, self.params.sensor_damping,
                        self.params.sample_time_s)
        continuous = np.zeros((3, 3))
        continuous[:2, :2] = [[0.0, 1.0], [-wn**2, -2 * zeta * wn]]
        continuous[1, 2] = wn**2
        discrete = expm(continuous * dt)  # exact ZOH of the shaft mode
        self._sensor = tuple(float(v) for v in (*discrete[:2, :2].ravel(), *discrete[:2, 2]))
        self.reset()

    def reset(self) -> None:
        """Back to rest at step 0 with the random stream restarted from the seed."""
        # the sensor starts settled on the idle output torque (drag of both clutches)
        idle = self._packed[17] * (self._packed[18] + 1.0)
        state = [0.0] * _STATE_SIZE
        state[_Z] = state[_DELAY] = idle
        self._state = tuple(state)
        self._rng = np.random.default_rng(self.seed)
        # step() takes its three normals from blocks drawn ahead (one draw of three cost 3 us
        # a sample); the stream is the same however it is cut, and simulate() takes what is
        # left of the block first
        self._noise, self._noise_at = [], 0
        self.step_index = 0
        self._row = None

    def sample(self) -> tuple[np.ndarray, float, dict[str, float]]:
        """Sensor readings of the current step (drawn once per step), and the ground truth.

        Returns (measured currents (2,), measured torque, ground truth at this step).
        """
        if self._row is None:
            at = self._noise_at
            if at == len(self._noise):
                self._noise, at = self._rng.standard_normal(3 * _NOISE_BLOCK_ROWS).tolist(), 0
            noise = self._noise
            self._noise_at = at + 3
            self._row = kernels.measure(self._state, self._packed, noise[at], noise[at + 1],
                                        noise[at + 2])
        row = self._row
        return np.array(row[:2]), row[2], dict(zip(TRUTH_FIELDS, row[3:], strict=True))

    def advance(self, command_a) -> None:
        """Apply command_a (2,) over the current step and move to the next."""
        if self._row is None:
            self.sample()
        command1, command2 = command_a
        self._state = kernels.advance(self._state, self._packed, self._sensor,
                                      float(command1), float(command2), self._row[11])
        self._row = None
        self.step_index += 1

    def step(self, command_a) -> tuple[np.ndarray, float, dict[str, float]]:
        """sample() the current step, then advance(command_a); returns the sample."""
        result = self.sample()
        self.advance(command_a)
        return result

    def simulate(self, commands_a: np.ndarray) -> PlantTrace:
        """Run a whole command sequence (N x 2); identical to N calls of step()."""
        from mrfdct_ros.plant import batch  # numba: only where whole sequences run

        if self._row is not None:
            raise RuntimeError('simulate() after sample(): finish the step with advance()')
        commands = np.ascontiguousarray(commands_a, dtype=float).reshape(-1, 2)
        ahead = np.array(self._noise[self._noise_at:]).reshape(-1, 3)[:commands.shape[0]]
        self._noise_at += ahead.size
        noise = np.concatenate([ahead, self._rng.standard_normal(
            (commands.shape[0] - len(ahead), 3))])
        out = np.empty((commands.shape[0], _OUT_SIZE))
        self._state = batch.run(self._state, self._packed, self._sensor, commands, noise, out)
        self.step_index += commands.shape[0]
        truth = {name: out[:, 3 + j].copy() for j, name in enumerate(TRUTH_FIELDS)}
        return PlantTrace(out[:, :2].copy(), out[:, 2].copy(), truth)
