"""Clutch-to-clutch shift profiles, torque split and shift-quality figures.

An upshift hands the output-torque demand T from clutch 1 to clutch 2 over the handover
time t_h: T_1 = (1 - phi(s)) T, T_2 = phi(s) T, s = (t - t0) / t_h, with phi a linear,
cosine or S-curve (quintic) profile. Derivatives follow by the product rule, so the
feedforward of each clutch gets an analytic reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ['PROFILES', 'ShiftMonitor', 'profile', 'split']

PROFILES = ('linear', 'cosine', 's_curve')


def profile(name: str, s):
    """phi(s), dphi/ds, d2phi/ds2 for s in [0, 1] (clipped outside)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    inside = (s > 0) & (s < 1)
    if name == 'linear':
        return s, np.where(inside, 1.0, 0.0), np.zeros_like(s)
    if name == 'cosine':
        return ((1 - np.cos(np.pi * s)) / 2, np.where(inside, np.pi / 2 * np.sin(np.pi * s), 0.0),
                np.where(inside, np.pi**2 / 2 * np.cos(np.pi * s), 0.0))
    if name == 's_curve':
        return (10 * s**3 - 15 * s**4 + 6 * s**5,
                np.where(inside, 30 * s**2 - 60 * s**3 + 30 * s**4, 0.0),
                np.where(inside, 60 * s - 180 * s**2 + 120 * s**3, 0.0))
    raise ValueError(f'profile: {name!r} is not one of {PROFILES}')


def split(name: str, s, handover_s: float, torque, rate, accel, upshift: bool = True):
    """Per-clutch shares ((T1, dT1, d2T1), (T2, dT2, d2T2)) of a demand during a handover."""
    phi, dphi, ddphi = profile(name, s)
    dphi, ddphi = dphi / handover_s, ddphi / handover_s**2
    if not upshift:  # downshift: clutch 2 hands back to clutch 1
        phi, dphi, ddphi = 1 - phi, -dphi, -ddphi
    on = (phi * torque, dphi * torque + phi * rate,
          ddphi * torque + 2 * dphi * rate + phi * accel)
    off = (torque - on[0], rate - on[1], accel - on[2])
    return off, on


@dataclass
class ShiftMonitor:
    """Invariants and quality figures of one shift, fed one sample at a time."""

    dt_s: float
    hole_tolerance_nm: float = 10.0
    max_overlap_s: float = 0.05
    release_fraction: float = 0.02
    slip_speed_rad_s: float = 150.0
    gear1_ratio: float = 2.425
    samples: list = field(default_factory=list)
    torque_hole_violations: int = 0
    tie_up_violations: int = 0
    _overlap_s: float = 0.0

    def add(self, reference_nm: float, measured_nm: float, share1_nm: float, share2_nm: float,
            capacity_nm: float, upshift: bool = True) -> None:
        """One step: check the invariants and keep the sample for the figures."""
        if capacity_nm < reference_nm - self.hole_tolerance_nm or \
                measured_nm < reference_nm - self.hole_tolerance_nm:
            self.torque_hole_violations += 1
        on, off = (share2_nm, share1_nm) if upshift else (share1_nm, share2_nm)
        carrying = on >= reference_nm * (1 - self.release_fraction)
        still_engaged = off > self.release_fraction * max(reference_nm, 1.0)
        self._overlap_s = self._overlap_s + self.dt_s if carrying and still_engaged else 0.0
        if self._overlap_s > self.max_overlap_s:
            self.tie_up_violations += 1
        self.samples.append((reference_nm, measured_nm, share1_nm, share2_nm))

    def figures(self) -> dict[str, float]:
        """Dip, overshoot, rate of change, slip energy and violation counts."""
        if not self.samples:
            return {'torque_dip_nm': 0.0, 'torque_overshoot_nm': 0.0,
                    'torque_rate_rms_nm_s': 0.0, 'torque_rate_peak_nm_s': 0.0,
                    'slip_energy_j': 0.0, 'torque_hole_violations': 0, 'tie_up_violations': 0}
        data = np.array(self.samples)
        reference, measured, share1, share2 = data.T
        # a 5 ms moving average keeps sensor noise out of the rate of change
        window = max(int(round(0.005 / self.dt_s)), 1)
        smooth = np.convolve(measured, np.ones(window) / window, mode='valid')
        rate = np.diff(smooth) / self.dt_s if len(smooth) > 1 else np.zeros(1)
        clutch_torque = share1 / self.gear1_ratio + share2  # torque in the slipping clutches
        return {
            'torque_dip_nm': float(max(np.max(reference - measured), 0.0)),
            'torque_overshoot_nm': float(max(np.max(measured - reference), 0.0)),
            'torque_rate_rms_nm_s': float(np.sqrt(np.mean(rate**2))),
            'torque_rate_peak_nm_s': float(np.max(np.abs(rate))),
            'slip_energy_j': float(np.sum(clutch_torque) * self.slip_speed_rad_s * self.dt_s),
            'torque_hole_violations': int(self.torque_hole_violations),
            'tie_up_violations': int(self.tie_up_violations),
        }
