"""Named plant profiles: complete bench physics, chosen by the plant's `profile` parameter.

* paper_bench (the default): calibrated against the paper's bench (docs/plant_calibration.md):
  low off-state drag and remanence, the torque reach the paper's references need, a torque
  curve the paper's linear model predicts within its stated errors, and a rate-dependent
  hysteresis loop that a richer structure still models visibly better.
* hysteretic: the first, uncalibrated assumptions (3 N*m of viscous drag per clutch, a large
  remanent Bouc-Wen loop, a strongly saturating curve); a stress case for the identifier.
"""

from __future__ import annotations

from dataclasses import dataclass

from mrfdct_ros.plant.params import ParameterError, PlantParams

__all__ = ['DEFAULT_PROFILE', 'PROFILES', 'PlantProfile', 'plant_profile']


@dataclass(frozen=True)
class PlantProfile:
    """A named set of bench physics and what it is for."""

    name: str
    summary: str
    params: PlantParams


PROFILES: dict[str, PlantProfile] = {p.name: p for p in (
    PlantProfile('paper_bench', 'calibrated against the paper (docs/plant_calibration.md)',
                 PlantParams()),
    PlantProfile('hysteretic', 'stress case: large drag and remanence, strongly saturating',
                 PlantParams(field_current_scale_a=2.0, bouc_wen_a=0.7, rate_dependence=0.5,
                             clutch1_capacity_nm=40.0, clutch2_capacity_nm=100.0,
                             viscous_nm_s=0.02, drag_nm=0.5)),
)}
DEFAULT_PROFILE = 'paper_bench'


def plant_profile(name) -> PlantProfile:
    """The profile called name; ParameterError naming the choices otherwise."""
    if not isinstance(name, str) or name not in PROFILES:
        raise ParameterError(f'profile: {name!r} is not one of {sorted(PROFILES)}')
    return PROFILES[name]
