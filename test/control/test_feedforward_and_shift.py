"""Feedforward from inverse models, shift profiles and the scheduler's state machine."""

import dataclasses

import numpy as np
import pytest
from helpers.models import excitation_segment, inverse_models

from mrfdct_ros.control import ControllerConfig, TorqueControlCore, check_inverse_model
from mrfdct_ros.control import references as refs
from mrfdct_ros.control.closed_loop import run_closed_loop
from mrfdct_ros.control.scheduler import ScenarioError, ShiftScheduler, load_scenarios
from mrfdct_ros.control.shift import ShiftMonitor, profile, split
from mrfdct_ros.control.torque_control import Reference
from mrfdct_ros.ident import Segment, fit_model
from mrfdct_ros.ident.features import compute_features, features_at
from mrfdct_ros.ident.spec import load_specs
from mrfdct_ros.plant import BenchPlant

DT = 0.001


@pytest.fixture(scope='module')
def models():
    return inverse_models()


def test_features_at_equals_compute_features_on_exact_derivatives(models):
    spec = models[1].spec
    ref = refs.RaisedCosine(10.0, 50.0, 1.5)
    t = np.arange(3000) * DT
    value, rate, accel = ref.sample(t)
    segment = Segment('sine', DT, {'output_torque_nm': value, 'clutch1_current_a': 0 * t})
    batch = compute_features(segment, spec).f
    for k in (500, 1500, 2500):  # inside: the SG estimate matches the analytic derivative
        single, _ = features_at(spec, {'output_torque_nm': (value[k], rate[k], accel[k])})
        assert np.allclose(single, batch[:, k], rtol=2e-3, atol=0.05)


def test_inverse_model_checks_name_the_problem(models):
    assert check_inverse_model(models[1], 1, DT) is None
    assert 'not gear 2' in check_inverse_model(models[1], 2, DT)
    assert 'differs' in check_inverse_model(models[1], 1, 0.002)
    forward = fit_model(load_specs('config/data/model_specs.yaml')['gear1_forward_paper'],
                        [excitation_segment(1, 20.0)])
    assert 'not inverse' in check_inverse_model(forward, 1, DT)
    core = TorqueControlCore(ControllerConfig())
    assert core.set_model(2, models[1]) is not None and core.feedforward[2] is None


def scaled(model, model_id, a_factor=1.0, b_factor=1.0):
    """The model with A and B (and every local model's) scaled."""
    return dataclasses.replace(model, model_id=model_id, a=model.a * a_factor,
                               b=model.b * b_factor,
                               bank=[(a * a_factor, b * b_factor) for a, b in model.bank])


def hold(core, steps, torque_nm=40.0, start=0):
    """Feedforward commands of clutch 1 at a constant demand."""
    reference = Reference(torque=(torque_nm, 0.0, 0.0), gear=1)
    return np.array([core.step((start + k) * DT, reference, torque_nm).commands[0]
                     for k in range(steps)])


def test_an_unstable_inverse_model_is_refused_and_the_old_one_kept(models):
    core = TorqueControlCore(ControllerConfig(mode='feedforward'), {1: models[1]})
    kept = core.feedforward[1]
    radius = models[1].spectral_radius
    unstable = scaled(models[1], 'gear1_unstable', a_factor=1.01 / radius)
    assert unstable.spectral_radius == pytest.approx(1.01)
    reason = core.set_model(1, unstable)
    assert reason == 'model gear1_unstable: unstable (spectral radius 1.0100)'
    assert core.feedforward[1] is kept
    with pytest.raises(ValueError, match='unstable'):
        TorqueControlCore(ControllerConfig(), {1: unstable})


def test_a_hot_swap_to_different_matrices_changes_the_feedforward_without_a_bump(models):
    """B 20 % larger: the command moves to the new model's current, smoothly."""
    core = TorqueControlCore(ControllerConfig(mode='feedforward'), {1: models[1]})
    before = hold(core, 500)
    stronger = scaled(models[1], 'gear1_stronger', b_factor=1.2)
    assert core.set_model(1, stronger) is None
    after = hold(core, 3000, start=500)
    settled = TorqueControlCore(ControllerConfig(mode='feedforward'), {1: stronger})
    target = hold(settled, 3000)[-1]
    assert abs(target - before[-1]) > 0.05  # the models really differ
    assert abs(after[0] - before[-1]) < 1e-6  # no step at the swap
    steps = np.abs(np.diff(np.concatenate([before[-1:], after])))
    assert steps.max() < 0.1 * abs(target - before[-1])  # no step later either
    assert after[-1] == pytest.approx(target, abs=1e-3)  # the new model's own current


def paper_group_rmse(models, mode, gear=1, frequency=1.5, amplitude=50.0, bias=10.0):
    t = np.arange(4000) * DT
    torque, rate, accel = refs.RaisedCosine(bias, amplitude, frequency).sample(t)
    core = TorqueControlCore(ControllerConfig(mode=mode), models)
    trace = run_closed_loop(BenchPlant(seed=3), core, gear, torque, rate, accel)
    error = trace['reference_nm'][1000:] - trace['measured_nm'][1000:]
    return float(np.sqrt(np.mean(error**2)))


# (gear, Hz, amplitude, bias), the RMSE the paper reports: gear 1 group b, gear 2 group c
@pytest.mark.parametrize('group, paper_rmse_nm', [((1, 1.5, 50.0, 10.0), 4.54),
                                                  ((2, 2.0, 40.0, 20.0), 2.6974)])
def test_feedforward_carries_the_load(models, group, paper_rmse_nm):
    """Issue #11's goals on paper_bench, in the batch closed loop.

    FF + PID <= 0.5 x the paper's RMSE and <= 0.7 x PID alone; the inverse model alone
    tracks at least as well as the paper's whole controller.
    """
    rmse = {mode: paper_group_rmse(models, mode, *group)
            for mode in ('feedforward_pid', 'pid', 'feedforward')}
    assert rmse['feedforward_pid'] <= 0.5 * paper_rmse_nm, rmse
    assert rmse['feedforward_pid'] <= 0.7 * rmse['pid'], rmse
    assert rmse['feedforward'] <= paper_rmse_nm, rmse


def test_the_clutch_without_a_share_is_released(models):
    from mrfdct_ros.control import Reference

    core = TorqueControlCore(ControllerConfig(mode='feedforward'), models)
    stepped = []

    class ZeroTorqueCurrent:  # an inverse model whose zero-torque steady state is 0.2 A
        model = models[1]

        def step(self, *share):
            stepped.append(share)
            return 0.2

    core.feedforward[1] = ZeroTorqueCurrent()
    for k in range(300):  # gear 2 engaged: clutch 1 carries nothing
        step = core.step(k * DT, Reference(2, (30.0, 0.0, 0.0)), 30.0)
        assert step.commands[0] == 0.0 and step.feedforward[0] == 0.0
    assert len(stepped) == 300  # still stepped, so its state is ready for a shift
    assert step.commands[1] > 0.1  # the engaged clutch's feedforward
    during_shift = core.step(0.3, Reference(2, (30.0, 0.0, 0.0), (10.0, -50.0, 0.0),
                                            (20.0, 50.0, 0.0)), 30.0)
    assert during_shift.commands[0] == pytest.approx(0.2)  # a share again: feedforward


@pytest.mark.parametrize('name', ['linear', 'cosine', 's_curve'])
def test_profiles_run_from_0_to_1_with_consistent_derivatives(name):
    s = np.linspace(0, 1, 2001)
    phi, dphi, ddphi = profile(name, s)
    assert phi[0] == 0.0 and phi[-1] == pytest.approx(1.0) and np.all(np.diff(phi) >= 0)
    assert np.allclose(np.gradient(phi, s)[5:-5], dphi[5:-5], atol=1e-3)
    if name != 'linear':
        assert np.allclose(np.gradient(dphi, s)[5:-5], ddphi[5:-5], atol=2e-2)


def test_split_shares_add_up_to_the_demand():
    s = np.linspace(0, 1, 101)
    off, on = split('s_curve', s, 0.3, 50.0, 10.0, 1.0)
    for a, b, total in zip(off, on, (50.0, 10.0, 1.0), strict=True):
        assert np.allclose(a + b, total)
    assert on[0][0] == 0.0 and off[0][-1] == pytest.approx(0.0)


@pytest.mark.parametrize('upshift', [True, False])
@pytest.mark.parametrize('name', ['linear', 'cosine', 's_curve'])
def test_split_derivatives_match_finite_differences_of_the_shares(name, upshift):
    """Each share's rate and acceleration against the numerical derivative of its value.

    The demand varies during the handover, so every product-rule term counts.
    """
    handover_s = 0.3
    t = np.linspace(0.0, handover_s, 30001)
    torque, rate, accel = 50 + 20 * np.sin(7 * t), 140 * np.cos(7 * t), -980 * np.sin(7 * t)
    for value, d1, d2 in split(name, t / handover_s, handover_s, torque, rate, accel, upshift):
        inner = slice(20, -20)  # the profiles' derivatives jump at s = 0 and 1
        assert np.allclose(np.gradient(value, t)[inner], d1[inner], rtol=0, atol=0.05)
        assert np.allclose(np.gradient(d1, t)[inner], d2[inner], rtol=0, atol=2.0)
    (clutch1, _, _), (clutch2, _, _) = split(name, np.array([0.0, 1.0]), handover_s,
                                             50.0, 0.0, 0.0, upshift)
    handing, taking = ([50.0, 0.0], [0.0, 50.0]) if upshift else ([0.0, 50.0], [50.0, 0.0])
    assert clutch1.tolist() == pytest.approx(handing) and clutch2.tolist() == pytest.approx(taking)


def feed_overlap(monitor, steps, on_nm, off_nm, reference_nm=40.0):
    for _ in range(steps):
        monitor.add(reference_nm, reference_nm, off_nm, on_nm, 2 * reference_nm)


def test_a_tie_up_is_counted_after_its_hold_time_and_re_arms():
    """Both clutches engaged: counted once the overlap outlasts max_overlap_s (50 steps)."""
    monitor = ShiftMonitor(dt_s=0.001, max_overlap_s=0.05)
    feed_overlap(monitor, 100, on_nm=40.0, off_nm=40.0)
    assert monitor.tie_up_violations == pytest.approx(50, abs=1)
    feed_overlap(monitor, 10, on_nm=40.0, off_nm=0.0)  # released: the hold time starts afresh
    feed_overlap(monitor, 45, on_nm=40.0, off_nm=40.0)
    assert monitor.tie_up_violations == pytest.approx(50, abs=1)
    assert monitor.figures()['tie_up_violations'] == monitor.tie_up_violations


@pytest.mark.parametrize(('on_nm', 'off_nm', 'counted'), [
    (40.0, 0.81, True), (40.0, 0.79, False),   # released below 2 % of the demand (0.8 N*m)
    (39.3, 40.0, True), (39.1, 40.0, False)])  # carrying from 98 % of the demand (39.2 N*m)
def test_the_tie_up_thresholds_are_the_configured_fractions(on_nm, off_nm, counted):
    monitor = ShiftMonitor(dt_s=0.001, max_overlap_s=0.05, release_fraction=0.02)
    feed_overlap(monitor, 100, on_nm=on_nm, off_nm=off_nm)
    assert (monitor.tie_up_violations > 0) == counted


def run_scheduler(scheduler, steps, measured=lambda ref: ref.torque[0]):
    events = []
    for k in range(steps):
        reference, event = scheduler.reference(k * DT)
        scheduler.observe(reference, measured(reference))
        if event:
            events.append((k, event))
    return events


def test_upshift_hands_the_demand_over_and_changes_gear():
    scheduler = ShiftScheduler(gear=1, idle_torque_nm=40.0)
    run_scheduler(scheduler, 10)
    scheduler.start_shift(2, 0.3, 'cosine', 10 * DT)
    assert scheduler.state == 3 and scheduler.target_gear == 2
    events = run_scheduler(scheduler, 400)
    (k, event), = events
    figures = event['shift_done']
    assert 300 <= k <= 312 and scheduler.gear == 2 and scheduler.state == 2
    assert figures['torque_hole_violations'] == 0 and figures['tie_up_violations'] == 0
    assert figures['shift_time_s'] == pytest.approx(0.3, abs=0.002)
    reference, _ = scheduler.reference(0.5)
    assert reference.clutch1[0] == 0.0 and reference.clutch2[0] == 40.0


def test_cancelled_shift_returns_to_the_original_gear():
    scheduler = ShiftScheduler(gear=1, idle_torque_nm=40.0)
    scheduler.start_shift(2, 0.3, 'linear', 0.0)
    run_scheduler(scheduler, 150)
    scheduler.cancel_shift(0.15)
    events = []
    for k in range(150, 600):
        reference, event = scheduler.reference(k * DT)
        if event:
            events.append(event)
    assert events and events[0]['shift_done']['cancelled']
    assert scheduler.gear == 1 and scheduler.shift is None
    reference, _ = scheduler.reference(0.7)
    assert reference.clutch2[0] == 0.0 and reference.clutch1[0] == 40.0


def test_a_torque_hole_is_counted():
    scheduler = ShiftScheduler(gear=1, idle_torque_nm=60.0)
    scheduler.start_shift(2, 0.3, 'cosine', 0.0)
    events = run_scheduler(scheduler, 400, measured=lambda ref: ref.torque[0] - 25.0)
    assert events[0][1]['shift_done']['torque_hole_violations'] > 250
    assert events[0][1]['shift_done']['torque_dip_nm'] == pytest.approx(25.0)


def test_shipped_scenarios_and_the_sine_reading(tmp_path):
    scenarios = load_scenarios('config/data/scenarios.yaml')
    group = scenarios['gear1_group_a']
    assert group.paper_rmse_nm == pytest.approx(3.855)
    sine = group.segments[1].trajectory
    values = sine.sample(np.arange(0, 1, DT))[0]
    assert values.min() == pytest.approx(10.0) and values.max() == pytest.approx(60.0)
    assert len([n for n in scenarios if n.startswith(('gear1_group', 'gear2_group'))]) == 10
    series = scenarios['upshift_series']
    scheduler = ShiftScheduler(gear=1)
    scheduler.start_scenario(series, 0.0)
    events = run_scheduler(scheduler, int(series.duration_s / DT) + 10)
    shifts = [e['shift_done'] for _, e in events if 'shift_done' in e]
    assert len(shifts) == 8 and all(s['tie_up_violations'] == 0 for s in shifts)
    assert any('scenario_done' in e for _, e in events)
    (tmp_path / 's.yaml').write_text('scenarios:\n  x: {type: sine, gear: 3}\n')
    with pytest.raises(ScenarioError, match=r's\.yaml: scenario x: gear 3 is not 1 or 2'):
        load_scenarios(tmp_path / 's.yaml')
    with pytest.raises(ScenarioError, match='starts in gear 2; gear 1 is engaged'):
        ShiftScheduler(gear=1).start_scenario(scenarios['gear2_group_a'], 0.0)


def test_scenario_sample_matches_the_scheduler_reference():
    scenario = load_scenarios('config/data/scenarios.yaml')['gear1_group_c']
    t = np.arange(0, scenario.duration_s, 0.01)
    total = scenario.sample(t)
    scheduler = ShiftScheduler(gear=1)
    scheduler.start_scenario(scenario, 0.0)
    for k, time_s in enumerate(t):
        reference, _ = scheduler.reference(time_s)
        assert reference.torque == pytest.approx((total[0][k], total[1][k], total[2][k]))
