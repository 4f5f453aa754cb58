"""TorqueControlCore with hand-made one-state inverse models: every decision checked exactly.

The models are small enough to run by hand here (x[k+1] = a x + b f, I = c x + d f), so each
feedforward current is compared with an independent computation, not with the core itself.
"""

import dataclasses

import numpy as np
import pytest

from mrfdct_ros.control import ControllerConfig, Reference, TorqueControlCore
from mrfdct_ros.control.pid import PidGains
from mrfdct_ros.ident.features import features_at
from mrfdct_ros.ident.model import LinearModel
from mrfdct_ros.ident.spec import load_specs

DT = 0.001
SPECS = load_specs('config/data/model_specs.yaml')


def hand_model(gear, a=0.9, b=(0.002, 0.0004, 0.00001), d=(0.001, 0.0, 0.0)):
    spec = SPECS[f'gear{gear}_inverse_paper']
    return LinearModel(spec, a=np.array([[a]]), b=np.array([b]), c=np.array([[1.0]]),
                       d=np.array([d]), model_id=f'hand{gear}')


class ByHand:
    """The same one-state filter, stepped here."""

    def __init__(self, model, torque_nm=0.0):
        f0, _ = features_at(model.spec, {'output_torque_nm': (torque_nm, 0.0, 0.0)})
        self.model = model
        self.x = float(model.b[0] @ f0) / (1.0 - float(model.a[0, 0]))  # at rest

    def step(self, share):
        f, _ = features_at(self.model.spec, {'output_torque_nm': share})
        current = self.x + float(self.model.d[0] @ f)
        self.x = float(self.model.a[0, 0]) * self.x + float(self.model.b[0] @ f)
        return current


def shares_at(k):
    """A handover from clutch 1 to clutch 2 over 100 samples at 40 N*m, then clutch 2 only."""
    phi = min(k / 100.0, 1.0)
    rate = 40.0 / 0.1 if k < 100 else 0.0
    return (40.0 * (1 - phi), -rate, 0.0), (40.0 * phi, rate, 0.0)


def test_each_clutch_gets_its_own_models_current_for_its_share():
    models = {1: hand_model(1), 2: hand_model(2, a=0.8, b=(0.003, 0.0002, 0.0))}
    core = TorqueControlCore(ControllerConfig(mode='feedforward'), models)
    by_hand = {1: ByHand(models[1]), 2: ByHand(models[2])}
    for k in range(150):
        share1, share2 = shares_at(k)
        step = core.step(k * DT, Reference(1, (40.0, 0.0, 0.0), share1, share2), 40.0)
        expected = [by_hand[1].step(share1), by_hand[2].step(share2)]
        # a clutch with no share is released (zero), its filter still stepped
        expected = [e if s[0] > 0.0 or s[1] != 0.0 else 0.0
                    for e, s in zip(expected, (share1, share2), strict=True)]
        np.testing.assert_allclose(step.feedforward, expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(step.commands, np.clip(expected, 0.0, 2.0))
        assert (step.p, step.i, step.d) == (0.0, 0.0, 0.0) and step.error == 0.0
        assert step.active_clutch == (1 if share1[0] >= share2[0] else 2)


def test_without_shares_the_gears_clutch_carries_everything():
    assert Reference(1, (30.0, 1.0, 2.0)).shares() == ((30.0, 1.0, 2.0), (0.0, 0.0, 0.0))
    assert Reference(2, (30.0, 1.0, 2.0)).shares() == ((0.0, 0.0, 0.0), (30.0, 1.0, 2.0))
    only_one = Reference(2, (30.0, 0.0, 0.0), clutch1=(30.0, 0.0, 0.0))
    assert only_one.shares() == ((0.0, 0.0, 0.0), (30.0, 0.0, 0.0))  # both or none count


def test_the_pid_acts_through_the_clutch_with_the_larger_share_with_its_gears_gains():
    gains = {1: PidGains(kp=0.01, ki=0.0), 2: PidGains(kp=0.05, ki=0.0)}
    core = TorqueControlCore(ControllerConfig(mode='pid', gains=gains))
    reference = Reference(1, (40.0, 0.0, 0.0), (30.0, 0.0, 0.0), (10.0, 0.0, 0.0))
    step = core.step(0.0, reference, 30.0)
    assert step.active_clutch == 1 and step.error == 10.0
    assert step.commands.tolist() == [pytest.approx(0.1), 0.0] and step.p == pytest.approx(0.1)
    tie = Reference(1, (40.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 0.0, 0.0))
    assert core.step(DT, tie, 30.0).active_clutch == 1  # a tie stays with clutch 1
    reference = Reference(2, (40.0, 0.0, 0.0), (10.0, 0.0, 0.0), (30.0, 0.0, 0.0))
    step = core.step(2 * DT, reference, 30.0)
    assert step.active_clutch == 2 and core.active_clutch == 2
    # clutch 2 takes over bumplessly (the command continues at 0.1 A) with gear 2's kp 0.05
    assert step.commands[0] == 0.0 and step.commands[1] == pytest.approx(0.1)
    assert step.p == pytest.approx(0.5)
    core.set_gains(2, PidGains(kp=0.02, ki=0.0))
    assert core.step(3 * DT, reference, 30.0).p == pytest.approx(0.2)
    core.set_gains(1, PidGains(kp=0.5, ki=0.0))  # not the active gear: no effect now
    assert core.step(4 * DT, reference, 30.0).p == pytest.approx(0.2)
    assert core.config.gains[1].kp == 0.5


def test_modes_combine_the_feedforward_and_the_pid():
    models = {1: hand_model(1), 2: hand_model(2)}
    reference = Reference(1, (40.0, 0.0, 0.0))
    gains = {1: PidGains(kp=0.01, ki=0.0), 2: PidGains(kp=0.01, ki=0.0)}
    steps = {}
    for mode in ('feedforward_pid', 'pid', 'feedforward'):
        core = TorqueControlCore(ControllerConfig(mode=mode, gains=dict(gains)), models)
        steps[mode] = core.step(0.0, reference, 35.0)
    ff = ByHand(models[1]).step((40.0, 0.0, 0.0))
    assert steps['feedforward'].commands[0] == pytest.approx(ff)
    assert steps['pid'].commands[0] == pytest.approx(0.05) and steps['pid'].feedforward[0] == 0.0
    assert steps['feedforward_pid'].commands[0] == pytest.approx(ff + 0.05)
    core = TorqueControlCore(ControllerConfig(mode='feedforward', gains=dict(gains)), models)
    core.set_mode('pid')
    assert core.config.mode == 'pid'
    assert core.step(0.0, reference, 35.0).commands[0] == pytest.approx(0.05)
    with pytest.raises(ValueError, match="^mode: 'open' is not one of"):
        core.set_mode('open')
    assert core.config.mode == 'pid'
    with pytest.raises(ValueError, match="mode: 'open' is not one of"):
        ControllerConfig(mode='open')


def test_commands_are_clamped_and_saturation_reported():
    strong = hand_model(1, a=0.5, b=(0.05, 0.0, 0.0))  # 40 N*m -> 4 A at rest
    core = TorqueControlCore(ControllerConfig(mode='feedforward', i_max_a=1.5), {1: strong})
    for k in range(10):  # from rest at zero torque: x = 4 (1 - 0.5^k)
        step = core.step(k * DT, Reference(1, (40.0, 0.0, 0.0)), 40.0)
    assert step.feedforward[0] == pytest.approx(4.0 * (1 - 0.5**9) + 0.04)
    assert step.commands[0] == 1.5 and step.saturated
    for k in range(10, 40):  # at 10 N*m it settles at 1.0 + 0.01 A, inside the limit
        calm = core.step(k * DT, Reference(1, (10.0, 0.0, 0.0)), 10.0)
    assert calm.commands[0] == pytest.approx(1.01) and not calm.saturated


def test_a_model_set_mid_run_starts_at_rest_at_the_current_share():
    core = TorqueControlCore(ControllerConfig(mode='feedforward'))
    reference = Reference(1, (25.0, 0.0, 0.0))
    core.step(0.0, reference, 25.0)  # no model yet: nothing
    model = hand_model(1)
    assert core.set_model(1, model) is None
    first = core.step(DT, reference, 25.0).feedforward[0]
    assert first == pytest.approx(ByHand(model, 25.0).step((25.0, 0.0, 0.0)))
    assert 'not gear 1' in core.set_model(1, hand_model(2))
    unstable = dataclasses.replace(hand_model(1), a=np.array([[1.0]]), model_id='flat')
    assert core.set_model(1, unstable) == 'model flat: unstable (spectral radius 1.0000)'
    assert core.feedforward[1].model is model
    core.reset()
    assert core.step(2 * DT, Reference(1, (0.0, 0.0, 0.0)), 0.0).feedforward[0] == 0.0


def test_the_inverse_model_checks_are_exact():
    from mrfdct_ros.control.feedforward import InverseFeedforward, check_inverse_model
    from mrfdct_ros.ident.errors import IdentificationError

    model = hand_model(1)
    assert check_inverse_model(model, 1, DT) is None
    off_dt = dataclasses.replace(model, spec=dataclasses.replace(model.spec, dt_s=0.0010001))
    assert check_inverse_model(off_dt, 1, DT) == (
        "model hand1: dt 0.0010001 s differs from the controller's 0.001 s")
    flat = dataclasses.replace(model, a=np.array([[1.0]]), model_id='flat')
    with pytest.raises(IdentificationError, match=r'^model flat: no steady state \(I - A '
                                                   r'singular\)$'):
        InverseFeedforward(flat)
    filt = InverseFeedforward(model)
    filt.step(30.0, 100.0, 0.0)
    filt.reset()  # at rest at zero torque: the state is the zero-torque steady state
    assert filt.state.tolist() == [0.0] and filt.offset_a == 0.0
    filt.reset(30.0)
    assert filt.state[0] == pytest.approx(0.002 * 30.0 / (1 - 0.9))
    # output() is this sample's current without stepping: at rest, d f on top of the state
    assert filt.output(30.0) == pytest.approx(0.6 + 0.001 * 30.0)
    assert filt.state[0] == pytest.approx(0.6)


def test_the_batch_closed_loop_records_what_it_commanded():
    from mrfdct_ros.control.closed_loop import run_closed_loop
    from mrfdct_ros.plant import BenchPlant

    n = 300
    torque, rate, accel = np.full(n, 30.0), np.zeros(n), np.zeros(n)
    gains = {1: PidGains(kp=0.01, ki=2.0), 2: PidGains(kp=0.01, ki=2.0)}
    trace = run_closed_loop(BenchPlant(seed=2), TorqueControlCore(
        ControllerConfig(mode='pid', gains=gains)), 1, torque, rate, accel)
    assert set(trace) == {'reference_nm', 'measured_nm', 'commands_a'}
    assert trace['commands_a'].shape == (n, 2) and np.all(trace['commands_a'][:, 1] == 0.0)
    # the same loop by hand: the plant sampled, the core stepped, the command applied
    plant, core = BenchPlant(seed=2), TorqueControlCore(ControllerConfig(mode='pid',
                                                                        gains=dict(gains)))
    for k in range(n):
        _, measured, _ = plant.sample()
        step = core.step(k * 0.001, Reference(1, (30.0, 0.0, 0.0)), measured)
        plant.advance(step.commands)
        assert trace['measured_nm'][k] == measured
        np.testing.assert_array_equal(trace['commands_a'][k], step.commands)
    assert np.all(trace['commands_a'][-50:, 0] > 0.1)  # clutch 1 carries in gear 1
