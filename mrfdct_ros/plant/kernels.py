"""One step of the bench physics on plain floats: the node's path, and the batch loop's source.

The plant node steps once per sample, and plain Python on floats is as fast there as a
compiled call (the call's argument boxing costs what the arithmetic does). The node then
need not import numba: its import and cache load took 1.3 s of every plant start.
plant/batch.py compiles run() (and with it these same functions) with numba for
BenchPlant.simulate(), so the two paths give the same numbers to the bit. run() lives here, not
there: numba's cache of a compiled function is checked against its own file only, so a cache
of run() in another file would keep an old kernel after this one changed.

pk is the packed parameter tuple of physics._pack(); state the nine floats of physics.py.
"""

from __future__ import annotations

import math

__all__ = ['CARLSON_FIELD', 'advance', 'coil', 'measure', 'run']

CARLSON_FIELD = 6.33e-6


def measure(state, pk, noise0, noise1, noise2):
    """Sensor readings (i1, i2, torque) and the ground truth of the current step: 12 floats."""
    (dt, i_max, driver_gain, v_dt_l, vfw_dt_l, r_dt_l, mag_gain, bw_a, bw_beta, bw_gamma,
     rate_dep, rate_ref, field_sat, i_field, carlson, k1, k2, drag, ratio,
     t_range, t_lsb, i_lsb, t_noise, i_noise) = pk
    i1, i2, x1, x2, h1, h2 = state[0], state[1], state[2], state[3], state[4], state[5]
    t1 = k1 * carlson * math.tanh(
        CARLSON_FIELD * (field_sat * math.tanh(max(x1 - h1, 0.0) / i_field))) + drag
    t2 = k2 * carlson * math.tanh(
        CARLSON_FIELD * (field_sat * math.tanh(max(x2 - h2, 0.0) / i_field))) + drag
    reading = min(max(state[8] + t_noise * noise0, -t_range), t_range)
    return (round((i1 + i_noise * noise1) / i_lsb) * i_lsb,
            round((i2 + i_noise * noise2) / i_lsb) * i_lsb,
            round(reading / t_lsb) * t_lsb,
            i1, i2, x1, x2, h1, h2, t1, t2, ratio * t1 + t2)


def coil(i, x, h, command, pk):
    """One clutch's coil current, magnetising current and hysteresis after one step."""
    (dt, i_max, driver_gain, v_dt_l, vfw_dt_l, r_dt_l, mag_gain, bw_a, bw_beta, bw_gamma,
     rate_dep, rate_ref, field_sat, i_field, carlson, k1, k2, drag, ratio,
     t_range, t_lsb, i_lsb, t_noise, i_noise) = pk
    command = min(max(command, 0.0), i_max)
    step = (command - i) * driver_gain
    # the supply bounds the slew; a unipolar driver decays through the freewheel voltage
    step = min(max(step, -vfw_dt_l - r_dt_l * i), v_dt_l - r_dt_l * i)
    i_new = max(i + step, 0.0)
    x_new = x + (i_new - x) * mag_gain
    dx = x_new - x
    if dx != 0.0:  # Bouc-Wen solved exactly over the step
        amplitude = bw_a * (1.0 + rate_dep * math.tanh(abs(dx) / dt / rate_ref))
        sign_h = 1.0 if h > 0.0 else (-1.0 if h < 0.0 else 0.0)
        kappa = bw_beta * (1.0 if dx > 0.0 else -1.0) + bw_gamma * sign_h
        h_inf = amplitude / kappa
        h = h_inf + (h - h_inf) * math.exp(-kappa * dx)
    return i_new, x_new, h


def advance(state, pk, sensor, command1, command2, output_torque_nm):
    """The nine state floats after one step under the commands held over it.

    sensor is the shaft mode's exact discretisation (phi00, phi01, phi10, phi11, gamma0,
    gamma1), driven by the true output torque of the step.
    """
    phi00, phi01, phi10, phi11, gamma0, gamma1 = sensor
    z0, z1 = state[6], state[7]
    i1, x1, h1 = coil(state[0], state[2], state[4], command1, pk)
    i2, x2, h2 = coil(state[1], state[3], state[5], command2, pk)
    return (i1, i2, x1, x2, h1, h2,
            phi00 * z0 + phi01 * z1 + gamma0 * output_torque_nm,
            phi10 * z0 + phi11 * z1 + gamma1 * output_torque_nm,
            z0)  # one sample of delay


def run(state, pk, sensor, commands, noise, out):
    """measure(), then advance() by one command, for each row of commands (N x 2).

    The rows go into out (N x 12); noise is N x 3. Returns the state after the last row.
    """
    for k in range(commands.shape[0]):
        row = measure(state, pk, noise[k, 0], noise[k, 1], noise[k, 2])
        for j in range(12):
            out[k, j] = row[j]
        state = advance(state, pk, sensor, commands[k, 0], commands[k, 1], row[11])
    return state
