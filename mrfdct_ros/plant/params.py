"""Bench physics parameters, with units in the names.

The defaults are the `paper_bench` profile (mrfdct_ros.plant.profiles, calibrated against
the paper: docs/plant_calibration.md); a parameter file names a profile and may override
single values (config/plant.yaml).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import yaml

__all__ = ['PHYSICS_DESCRIPTIONS', 'PlantParams', 'ParameterError']


class ParameterError(ValueError):
    """A plant parameter is missing, unknown or out of range; the message names it."""


@dataclass(frozen=True)
class PlantParams:
    """Physics of the locked MRFDCT bench (defaults: the paper_bench profile).

    The choice of each paper_bench value, and what it is measured to give, is in
    docs/plant_calibration.md.
    """

    sample_time_s: float = 0.001
    i_max_a: float = 2.0
    coil_resistance_ohm: float = 4.0
    coil_inductance_h: float = 0.12
    driver_time_constant_s: float = 0.005
    supply_voltage_v: float = 24.0
    freewheel_voltage_v: float = 0.7
    magnetising_time_constant_s: float = 0.004
    field_saturation_a_m: float = 250e3
    field_current_scale_a: float = 4.6
    bouc_wen_a: float = 0.27
    bouc_wen_beta_per_a: float = 10.0
    bouc_wen_gamma_per_a: float = 7.5
    rate_dependence: float = 1.0
    rate_reference_a_s: float = 5.0
    volume_fraction: float = 0.32
    clutch1_capacity_nm: float = 58.0
    clutch2_capacity_nm: float = 127.0
    viscous_nm_s: float = 0.0013
    drag_nm: float = 0.13
    planetary_ratio: float = 1.5
    planetary_efficiency: float = 0.97
    slip_speed_rad_s: float = 150.0
    slip_smoothing_rad_s: float = 1.0
    sensor_natural_frequency_rad_s: float = 2 * math.pi * 60.0
    sensor_damping: float = 0.2
    torque_noise_nm: float = 0.3
    torque_range_nm: float = 200.0
    torque_bits: int = 12
    current_noise_a: float = 0.02
    current_lsb_a: float = 0.0066

    def __post_init__(self):
        """Validate ranges; raise ParameterError naming the parameter."""
        positive = [f.name for f in fields(self) if f.name not in (
            'rate_dependence', 'torque_noise_nm', 'current_noise_a', 'drag_nm', 'viscous_nm_s',
            'freewheel_voltage_v')]
        for name in positive:
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ParameterError(f'physics.{name}: must be positive and finite, got {value}')
        for name in ('rate_dependence', 'torque_noise_nm', 'current_noise_a', 'drag_nm',
                     'viscous_nm_s', 'freewheel_voltage_v'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ParameterError(f'physics.{name}: must be >= 0 and finite, got {value}')
        if not 0 < self.planetary_efficiency <= 1:
            raise ParameterError('physics.planetary_efficiency: must be in (0, 1], '
                                 f'got {self.planetary_efficiency}')
        if self.bouc_wen_gamma_per_a >= self.bouc_wen_beta_per_a:
            raise ParameterError('physics.bouc_wen_gamma_per_a: must be below bouc_wen_beta_per_a '
                                 '(otherwise the hysteresis state diverges)')
        if self.supply_voltage_v <= self.coil_resistance_ohm * self.i_max_a:
            raise ParameterError(
                f'physics.supply_voltage_v: {self.supply_voltage_v} V cannot drive i_max_a '
                f'{self.i_max_a} A through {self.coil_resistance_ohm} ohm')

    @property
    def gear1_ratio(self) -> float:
        """Output torque per clutch-1 torque: eta (1 + k)."""
        return self.planetary_efficiency * (1.0 + self.planetary_ratio)

    @classmethod
    def from_mapping(cls, values: dict, base: PlantParams | None = None) -> PlantParams:
        """Build from a flat mapping over base (default: the defaults); unknown keys named."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f'unknown physics parameter(s) {unknown}')
        types = {f.name: f.type for f in fields(cls)}
        try:
            coerced = {k: (int(v) if types[k] in (int, 'int') else float(v))
                       for k, v in values.items()}
        except (TypeError, ValueError) as exc:
            raise ParameterError(f'physics parameter is not a number: {exc}') from None
        return replace(base, **coerced) if base is not None else cls(**coerced)

    @classmethod
    def from_yaml(cls, path: str | Path) -> PlantParams:
        """The physics a ROS parameter file gives: its profile, then its physics overrides.

        Reads /**: ros__parameters: {profile: <name>, physics: {...}} (profile default
        paper_bench).
        """
        from mrfdct_ros.plant.profiles import plant_profile  # profiles build PlantParams
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ParameterError(f'{path}: cannot read ({exc})') from None
        section = next((v.get('ros__parameters', {}) for v in data.values()
                        if isinstance(v, dict)), {})
        try:
            base = plant_profile(section.get('profile', 'paper_bench')).params
            return cls.from_mapping(section.get('physics', {}) or {}, base)
        except ParameterError as exc:
            raise ParameterError(f'{path}: {exc}') from None

    def to_dict(self) -> dict:
        """Plain mapping of every parameter."""
        return asdict(self)


# What each value is, for the plant's parameter descriptors (`ros2 param describe`)
PHYSICS_DESCRIPTIONS = {
    'sample_time_s': 'sample period of the bench, s',
    'i_max_a': 'largest coil current the current driver delivers, A',
    'coil_resistance_ohm': 'coil resistance, ohm',
    'coil_inductance_h': 'coil inductance (with the resistance: the L/R time constant), H',
    'driver_time_constant_s': "current driver's own response time constant, s",
    'supply_voltage_v': "current driver's supply: the fastest rise is set by it, V",
    'freewheel_voltage_v': 'voltage across the freewheel diode when the coil current decays, V',
    'magnetising_time_constant_s': 'lag of the magnetic field behind the coil current, s',
    'field_saturation_a_m': 'field strength at which the MR fluid saturates, A/m',
    'field_current_scale_a': 'coil current that gives a field of saturation scale, A',
    'bouc_wen_a': 'Bouc-Wen hysteresis: weight of the hysteretic state in the field',
    'bouc_wen_beta_per_a': 'Bouc-Wen hysteresis: beta (loop shape), 1/A',
    'bouc_wen_gamma_per_a': 'Bouc-Wen hysteresis: gamma, below beta (loop shape), 1/A',
    'rate_dependence': 'how much the loop widens with the rate of change of current (0: none)',
    'rate_reference_a_s': 'current rate at which the rate dependence reaches its scale, A/s',
    'volume_fraction': 'volume fraction of magnetic particles in the MR fluid',
    'clutch1_capacity_nm': 'clutch 1 (gear 1) torque at a saturated field, N*m',
    'clutch2_capacity_nm': 'clutch 2 (gear 2) torque at a saturated field, N*m',
    'viscous_nm_s': 'viscous torque of the fluid per rad/s of slip, per clutch, N*m*s',
    'drag_nm': 'drag torque of an unenergised clutch, N*m',
    'planetary_ratio': 'planetary gear ratio k: gear 1 multiplies clutch 1 torque by 1 + k',
    'planetary_efficiency': 'efficiency of the planetary gear, 0..1',
    'slip_speed_rad_s': 'slip speed of the clutches on the locked bench, rad/s',
    'slip_smoothing_rad_s': 'slip speed over which the friction sign is smoothed, rad/s',
    'sensor_natural_frequency_rad_s': 'torque sensor and shaft: natural frequency, rad/s',
    'sensor_damping': 'torque sensor and shaft: damping ratio',
    'torque_noise_nm': 'torque sensor noise, standard deviation, N*m',
    'torque_range_nm': 'torque sensor full range (+-), N*m',
    'torque_bits': 'torque sensor resolution over its range, bits',
    'current_noise_a': 'coil current sensor noise, standard deviation, A',
    'current_lsb_a': 'coil current sensor resolution (one least significant bit), A',
}
