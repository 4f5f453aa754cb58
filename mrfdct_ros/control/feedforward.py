"""Feedforward current from an inverse model (paper Fig. 9): I_ff = model(T, dT/dt, d2T/dt2).

The inverse model x[k+1] = A x[k] + B f[k], I[k] = C x[k] + D f[k] runs as a filter on the
reference: its state is its own past output (and, with delays, earlier outputs/features), so
it needs only the reference and its derivatives, never the measurement.
"""

from __future__ import annotations

import math

import numpy as np

from mrfdct_ros.ident import features as feat
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.model import LinearModel

__all__ = ['HOT_SWAP_BLEND_S', 'InverseFeedforward', 'check_inverse_model']

# A model swapped in mid-run takes over from the old one's current with this time constant:
# long against the 1 ms sample, short against a test sine's period.
HOT_SWAP_BLEND_S = 0.05


def check_inverse_model(model: LinearModel, gear: int, dt_s: float,
                        tolerance: float = 1e-9) -> str | None:
    """Why this model cannot serve as gear's feedforward, or None if it can."""
    spec = model.spec
    if spec.direction != 'inverse':
        return f'model {model.model_id}: direction is {spec.direction}, not inverse'
    if spec.gear != gear:
        return f'model {model.model_id}: identified for gear {spec.gear}, not gear {gear}'
    if abs(spec.dt_s - dt_s) > tolerance * dt_s:
        return f"model {model.model_id}: dt {spec.dt_s} s differs from the controller's {dt_s} s"
    if model.spectral_radius >= 1.0:
        return f'model {model.model_id}: unstable (spectral radius {model.spectral_radius:.4f})'
    if len(spec.inputs) != 1 or len(spec.states) != 1:
        return f'model {model.model_id}: needs one torque input and one current output'
    return None


class InverseFeedforward:
    """Step an inverse model with reference samples (value, first, second derivative)."""

    def __init__(self, model: LinearModel):
        """Start from the model's steady state for a zero reference."""
        self.model = model
        self.channel = model.spec.inputs[0].channel
        self.offset_decay = math.exp(-model.spec.dt_s / HOT_SWAP_BLEND_S)
        self.reset()

    def reset(self, torque_nm: float = 0.0) -> None:
        """State at rest at a constant reference torque_nm (steady state of the model)."""
        self.offset_a = 0.0
        f, regime = feat.features_at(self.model.spec, {self.channel: (torque_nm, 0.0, 0.0)})
        a, b = self.model.matrices(regime)
        n = a.shape[0]
        try:
            self.state = np.linalg.solve(np.eye(n) - a, b @ f)
        except np.linalg.LinAlgError:
            raise IdentificationError(
                f'model {self.model.model_id}: no steady state (I - A singular)') from None

    def output(self, torque_nm: float, rate_nm_s: float = 0.0, accel_nm_s2: float = 0.0) -> float:
        """The current this sample would get, without advancing the state."""
        f, _ = feat.features_at(self.model.spec,
                                {self.channel: (torque_nm, rate_nm_s, accel_nm_s2)})
        return self._current(f)

    def _current(self, f: np.ndarray) -> float:
        return float((self.model.c @ self.state + self.model.d @ f)[0]) + self.offset_a

    def continue_from(self, current_a: float, share: tuple[float, float, float]) -> None:
        """Take over from another model that gives current_a for this share (a hot swap).

        This model starts settled at the share's torque; the difference to current_a is
        carried as an offset that fades with the time constant HOT_SWAP_BLEND_S, so the
        command moves from the old model's current to this model's without a step.
        """
        self.reset(share[0])
        self.offset_a = current_a - self.output(*share)

    def step(self, torque_nm: float, rate_nm_s: float, accel_nm_s2: float) -> float:
        """Feedforward current for this sample, then advance the model's state."""
        f, regime = feat.features_at(self.model.spec,
                                     {self.channel: (torque_nm, rate_nm_s, accel_nm_s2)})
        a, b = self.model.matrices(regime)
        current = self._current(f)
        self.state = a @ self.state + b @ f
        self.offset_a *= self.offset_decay
        return current
