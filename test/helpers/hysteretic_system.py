"""A small nonlinear hysteretic clutch-like test system (not the bench plant).

Coil lag (tau), a play operator (rate-independent hysteresis of half-width w), a saturating
torque curve and a drag floor: T = T_cap tanh(p / i_h) + T_d0, plus optional sensor noise.
"""

import numpy as np
from scipy.signal import lfilter

from mrfdct_ros.ident import Segment
from mrfdct_ros.ident.excitation import excitation_current as package_excitation

DT = 0.001


def simulate(current_a, tau_s=0.005, play_a=0.08, t_cap=40.0, i_h=1.2, drag=0.5,
             noise_nm=0.0, seed=0):
    """Output torque for a commanded current sequence (N*m)."""
    alpha = np.exp(-DT / tau_s)
    coil = lfilter([1 - alpha], [1, -alpha], current_a, zi=[alpha * current_a[0]])[0]
    play = np.empty_like(coil)
    p = coil[0]
    for k, x in enumerate(coil):  # the play operator is a recursion with a dead band
        p = min(max(p, x - play_a), x + play_a)
        play[k] = p
    torque = t_cap * np.tanh(np.maximum(play, 0.0) / i_h) + drag
    rng = np.random.default_rng(seed)
    return torque + noise_nm * rng.standard_normal(len(torque))


def excitation_current(duration_s=40.0, seed=1, i_max=2.0):
    """The package's excitation signal, limited to [0, i_max] A."""
    return np.clip(package_excitation(duration_s, DT, seed, high_a=0.9 * i_max), 0.0, i_max)


def sine_current(frequency_hz, amplitude_a, bias_a, duration_s=4.0):
    """Return bias + amplitude (1 - cos 2 pi f t) / 2, from bias up to bias + amplitude."""
    t = np.arange(int(duration_s / DT)) * DT
    return bias_a + amplitude_a * (1 - np.cos(2 * np.pi * frequency_hz * t)) / 2


def segment(name, current, held_out=False, noise_nm=0.0, seed=0):
    """A Segment with channels current_a and torque_nm."""
    torque = simulate(current, noise_nm=noise_nm, seed=seed)
    return Segment(name, DT, {'current_a': current, 'torque_nm': torque}, held_out=held_out)
