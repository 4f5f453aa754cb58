"""The torque controller's logic (no ROS): inverse-model feedforward per clutch + PID.

Each step takes the reference (total and per-clutch shares with derivatives) and the
measured output torque. Clutch j's feedforward comes from gear j's inverse model driven by
its share; the PID acts on the total torque error through the clutch carrying the larger
share (its gains are that gear's), with anti-windup on that clutch's clamped total command.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mrfdct_ros.control.feedforward import InverseFeedforward, check_inverse_model
from mrfdct_ros.control.pid import PidController, PidGains
from mrfdct_ros.ident.model import LinearModel

__all__ = ['MODES', 'ControlStep', 'ControllerConfig', 'Reference', 'TorqueControlCore']

MODES = ('feedforward_pid', 'pid', 'feedforward')


@dataclass
class Reference:
    """Reference of one step: total (T, dT, d2T), gear, and optional per-clutch shares."""

    gear: int
    torque: tuple[float, float, float]
    clutch1: tuple[float, float, float] | None = None
    clutch2: tuple[float, float, float] | None = None

    def shares(self):
        """Per-clutch shares; without explicit ones the gear's clutch carries everything."""
        if self.clutch1 is not None and self.clutch2 is not None:
            return self.clutch1, self.clutch2
        zero = (0.0, 0.0, 0.0)
        return (self.torque, zero) if self.gear == 1 else (zero, self.torque)


@dataclass
class ControllerConfig:
    """Mode, per-gear PID gains, limits and timing (SI units)."""

    mode: str = 'feedforward_pid'
    gains: dict[int, PidGains] = field(default_factory=lambda: {
        1: PidGains(kp=0.012, ki=2.5), 2: PidGains(kp=0.012, ki=2.5)})
    derivative_on: str = 'measurement'
    i_max_a: float = 2.0
    dt_nominal_s: float = 0.001
    dt_max_s: float = 0.05

    def __post_init__(self):
        """Refuse an unknown mode."""
        if self.mode not in MODES:
            raise ValueError(f'mode: {self.mode!r} is not one of {MODES}')


@dataclass
class ControlStep:
    """What one step decided (A), for ControllerState."""

    commands: np.ndarray
    feedforward: np.ndarray
    p: float
    i: float
    d: float
    saturated: bool
    active_clutch: int
    error: float


class TorqueControlCore:
    """Feedforward + PID torque control of both clutches."""

    def __init__(self, config: ControllerConfig, models: dict[int, LinearModel] | None = None):
        """Set up the PID (gear 1 gains first) and the feedforward filters of given models."""
        self.config = config
        self.pid = PidController(config.gains[1], 0.0, config.i_max_a, config.derivative_on,
                                 config.dt_nominal_s, dt_max=config.dt_max_s)
        self.feedforward: dict[int, InverseFeedforward | None] = {1: None, 2: None}
        self.active_clutch = 1
        self.last_shares = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        for gear, model in (models or {}).items():
            error = self.set_model(gear, model)
            if error:
                raise ValueError(error)

    def set_model(self, gear: int, model: LinearModel) -> str | None:
        """Use model as gear's feedforward; returns the reason if refused (old one kept)."""
        error = check_inverse_model(model, gear, self.config.dt_nominal_s)
        if error is None:
            feedforward = InverseFeedforward(model)
            share = tuple(float(v) for v in self.last_shares[gear - 1])
            previous = self.feedforward[gear]
            if previous is None:
                feedforward.reset(share[0])
            else:  # a swap mid-run continues from the old model's current (no bump)
                feedforward.continue_from(previous.output(*share), share)
            self.feedforward[gear] = feedforward
        return error

    def set_mode(self, mode: str) -> None:
        """Switch mode; the PID starts again from the command it takes over (bumpless)."""
        if mode not in MODES:
            raise ValueError(f'mode: {mode!r} is not one of {MODES}')
        self.config.mode = mode

    def set_gains(self, gear: int, gains: PidGains) -> None:
        """New gains for a gear (bumpless if it is the active one)."""
        self.config.gains[gear] = gains
        if gear == self.active_clutch:
            self.pid.set_gains(gains)

    def reset(self) -> None:
        """Zero the PID and put both feedforward filters at rest."""
        self.pid.reset()
        for ff in self.feedforward.values():
            if ff is not None:
                ff.reset()

    def step(self, time_s: float, reference: Reference, measured_nm: float,
             applied_a: float | None = None) -> ControlStep:
        """Commands (A) for both clutches for this step.

        applied_a: the current the driver really applied to the active clutch when it
        overrode this controller (its safe state: watchdog, e-stop, a fault). The PID then
        restarts bumpless from that current instead of from what it had integrated, so a
        stall of this controller does not end in a wound-up current.
        """
        mode = self.config.mode
        shares = reference.shares()
        self.last_shares = shares
        ff = np.zeros(2)
        for j, share in enumerate(shares, start=1):
            filt = self.feedforward[j]
            if filt is not None:
                value = filt.step(*share)  # always stepped: its state stays consistent
                # A clutch with no share is released: the inverse model's steady state at
                # zero torque need not be zero current, and any current there drags.
                carrying = share[0] > 0.0 or share[1] != 0.0
                ff[j - 1] = value if mode != 'pid' and carrying else 0.0
        active = 1 if shares[0][0] >= shares[1][0] else 2
        if active != self.active_clutch:  # the on-coming clutch takes over the PID, bumpless
            self.active_clutch = active
            self.pid.set_gains(self.config.gains[active])
        commands = np.clip(ff, 0.0, self.config.i_max_a)
        error = reference.torque[0] - measured_nm
        if mode == 'feedforward':
            return ControlStep(commands, ff, 0.0, 0.0, 0.0,
                               bool(commands[active - 1] != ff[active - 1]), active, error)
        if applied_a is not None:
            self.pid.enable(applied_a, float(ff[active - 1]), error)
            self.pid.restart_clock(time_s)
        out = self.pid.update(reference.torque[0], measured_nm, time_s,
                              feedforward=float(ff[active - 1]))
        commands[active - 1] = out.command
        # the idle clutch's feedforward clipped at zero is normal, not saturation
        return ControlStep(commands, ff, out.p, out.i, out.d, out.saturated, active, error)
