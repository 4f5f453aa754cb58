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

The two recursions that cannot be vectorised (slew-limited coil current, hysteresis) run in
one numba-compiled loop over samples; both clutches are updated together.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import expm

from mrfdct_ros.plant.params import PlantParams

__all__ = ['BenchPlant', 'PlantTrace', 'TRUTH_FIELDS']

CARLSON_PA = 271.7e3
CARLSON_EXPONENT = 1.5239
CARLSON_FIELD = 6.33e-6

# State vector: coil currents (2), magnetising currents (2), hysteresis (2), sensor mode (2),
# delayed sensor reading (1).
_I, _X, _H, _Z, _DELAY = 0, 2, 4, 6, 8
_STATE_SIZE = 9
# Output row: measured i1, i2, torque; then the ground truth.
TRUTH_FIELDS = ('clutch1_coil_current_a', 'clutch2_coil_current_a',
                'clutch1_magnetising_current_a', 'clutch2_magnetising_current_a',
                'clutch1_hysteresis_a', 'clutch2_hysteresis_a',
                'clutch1_torque_nm', 'clutch2_torque_nm', 'output_torque_nm')
_OUT_SIZE = 3 + len(TRUTH_FIELDS)


def _pack(p: PlantParams) -> np.ndarray:
    tau_y_max = CARLSON_PA * p.volume_fraction**CARLSON_EXPONENT * np.tanh(
        CARLSON_FIELD * p.field_saturation_a_m)
    slip = np.tanh(p.slip_speed_rad_s / p.slip_smoothing_rad_s)
    drag = slip * p.drag_nm + p.viscous_nm_s * p.slip_speed_rad_s
    dt = p.sample_time_s
    return np.array([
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


@numba.njit(cache=True)
def _clutch_torque(x, h, scale, field_sat, i_field, carlson):
    excitation = max(x - h, 0.0)
    field = field_sat * np.tanh(excitation / i_field)
    return scale * carlson * np.tanh(CARLSON_FIELD * field)


@numba.njit(cache=True)
def _measure(state, pk, noise, out):
    """Sensor readings and ground truth of the current step into out (one row)."""
    (dt, i_max, driver_gain, v_dt_l, vfw_dt_l, r_dt_l, mag_gain, bw_a, bw_beta, bw_gamma,
     rate_dep, rate_ref, field_sat, i_field, carlson, k1, k2, drag, ratio,
     t_range, t_lsb, i_lsb, t_noise, i_noise) = pk
    t1 = _clutch_torque(state[2], state[4], k1, field_sat, i_field, carlson) + drag
    t2 = _clutch_torque(state[3], state[5], k2, field_sat, i_field, carlson) + drag
    reading = min(max(state[8] + t_noise * noise[0], -t_range), t_range)
    out[0] = np.round((state[0] + i_noise * noise[1]) / i_lsb) * i_lsb
    out[1] = np.round((state[1] + i_noise * noise[2]) / i_lsb) * i_lsb
    out[2] = np.round(reading / t_lsb) * t_lsb
    for j in range(6):
        out[3 + j] = state[j]
    out[9] = t1
    out[10] = t2
    out[11] = ratio * t1 + t2


@numba.njit(cache=True)
def _advance(state, pk, sensor_phi, sensor_gamma, command1, command2, t_out):
    """Move the state one step under the commands held over it."""
    (dt, i_max, driver_gain, v_dt_l, vfw_dt_l, r_dt_l, mag_gain, bw_a, bw_beta, bw_gamma,
     rate_dep, rate_ref, field_sat, i_field, carlson, k1, k2, drag, ratio,
     t_range, t_lsb, i_lsb, t_noise, i_noise) = pk
    # sensor: one sample of delay, then the shaft mode driven by the true torque
    state[8] = state[6]
    z0 = sensor_phi[0, 0] * state[6] + sensor_phi[0, 1] * state[7] + sensor_gamma[0] * t_out
    z1 = sensor_phi[1, 0] * state[6] + sensor_phi[1, 1] * state[7] + sensor_gamma[1] * t_out
    state[6] = z0
    state[7] = z1
    for j in range(2):
        command = min(max(command1 if j == 0 else command2, 0.0), i_max)
        i = state[j]
        step = (command - i) * driver_gain
        step = min(max(step, -vfw_dt_l - r_dt_l * i), v_dt_l - r_dt_l * i)
        i_new = max(i + step, 0.0)
        x = state[2 + j]
        x_new = x + (i_new - x) * mag_gain
        dx = x_new - x
        h = state[4 + j]
        if dx != 0.0:
            amplitude = bw_a * (1.0 + rate_dep * np.tanh(abs(dx) / dt / rate_ref))
            kappa = bw_beta * np.sign(dx) + bw_gamma * np.sign(h)
            h_inf = amplitude / kappa
            h = h_inf + (h - h_inf) * np.exp(-kappa * dx)
        state[j] = i_new
        state[2 + j] = x_new
        state[4 + j] = h


@numba.njit(cache=True)
def _run(state, pk, sensor_phi, sensor_gamma, commands, noise, out):
    """Measure, then advance by one command, for each row of commands."""
    for k in range(commands.shape[0]):
        _measure(state, pk, noise[k], out[k])
        _advance(state, pk, sensor_phi, sensor_gamma, commands[k, 0], commands[k, 1],
                 out[k, 11])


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
        self._phi = np.ascontiguousarray(discrete[:2, :2])
        self._gamma = np.ascontiguousarray(discrete[:2, 2])
        self.reset()

    def reset(self) -> None:
        """Back to rest at step 0 with the random stream restarted from the seed."""
        self._state = np.zeros(_STATE_SIZE)
        self._state[_H:_H + 2] = 0.0
        # the sensor starts settled on the idle output torque (drag of both clutches)
        idle = self._packed[17] * (self._packed[18] + 1.0)
        self._state[_Z] = idle
        self._state[_DELAY] = idle
        self._rng = np.random.default_rng(self.seed)
        self.step_index = 0
        self._row = None

    def sample(self) -> tuple[np.ndarray, float, dict[str, float]]:
        """Sensor readings of the current step (drawn once per step), and the ground truth.

        Returns (measured currents (2,), measured torque, ground truth at this step).
        """
        if self._row is None:
            self._row = np.empty(_OUT_SIZE)
            _measure(self._state, self._packed, self._rng.standard_normal(3), self._row)
        row = self._row
        return row[:2].copy(), float(row[2]), dict(zip(TRUTH_FIELDS, row[3:].tolist(),
                                                       strict=True))

    def advance(self, command_a) -> None:
        """Apply command_a (2,) over the current step and move to the next."""
        if self._row is None:
            self.sample()
        command = np.asarray(command_a, dtype=float)
        _advance(self._state, self._packed, self._phi, self._gamma, float(command[0]),
                 float(command[1]), float(self._row[11]))
        self._row = None
        self.step_index += 1

    def step(self, command_a) -> tuple[np.ndarray, float, dict[str, float]]:
        """sample() the current step, then advance(command_a); returns the sample."""
        result = self.sample()
        self.advance(command_a)
        return result

    def simulate(self, commands_a: np.ndarray) -> PlantTrace:
        """Run a whole command sequence (N x 2); identical to N calls of step()."""
        if self._row is not None:
            raise RuntimeError('simulate() after sample(): finish the step with advance()')
        commands = np.ascontiguousarray(commands_a, dtype=float).reshape(-1, 2)
        noise = self._rng.standard_normal((commands.shape[0], 3))
        out = np.empty((commands.shape[0], _OUT_SIZE))
        _run(self._state, self._packed, self._phi, self._gamma, commands, noise, out)
        self.step_index += commands.shape[0]
        truth = {name: out[:, 3 + j].copy() for j, name in enumerate(TRUTH_FIELDS)}
        return PlantTrace(out[:, :2].copy(), out[:, 2].copy(), truth)
