"""Bench physics, each test against the behaviour it models."""

import numpy as np
import pytest

from mrfdct_ros.plant import BenchPlant, ParameterError, PlantParams

DT = 0.001


def run(commands, seed=0, **params):
    plant = BenchPlant(PlantParams(**params), seed=seed)
    return plant.simulate(np.asarray(commands, dtype=float))


def constant(c1, c2, n):
    return np.tile([c1, c2], (n, 1))


def test_coil_current_step_has_the_configured_time_constant():
    for tau in (0.005, 0.010):
        # a small step so the supply-limited slew does not bind
        commands = np.vstack([constant(0.5, 0, 300), constant(0.8, 0, 300)])
        coil = run(commands, driver_time_constant_s=tau).truth['clutch1_coil_current_a']
        remaining = coil[-1] - coil[300:330]  # coil[300] is the state the step starts from
        slope = np.polyfit(np.arange(30) * DT, np.log(remaining), 1)[0]
        assert -1 / slope == pytest.approx(tau, rel=0.10)


def test_large_step_is_slew_limited_by_the_supply_and_decays_through_the_freewheel():
    trace = run(np.vstack([constant(2.0, 0, 200), constant(0.0, 0, 400)]))
    coil = trace.truth['clutch1_coil_current_a']
    p = PlantParams()
    assert np.max(np.diff(coil[:200])) <= p.supply_voltage_v * DT / p.coil_inductance_h + 1e-12
    fall = -np.min(np.diff(coil[200:]))
    assert fall <= (p.freewheel_voltage_v + p.coil_resistance_ohm * 2.0) * DT / \
        p.coil_inductance_h + 1e-12
    assert coil.min() >= 0.0


def loop_width(frequency_hz, cycles=3):
    period = int(round(1 / frequency_hz / DT))
    phase = np.arange(cycles * period) % period / period
    triangle = 0.2 + 1.6 * np.where(phase < 0.5, 2 * phase, 2 - 2 * phase)
    truth = run(np.c_[triangle, np.zeros_like(triangle)]).truth
    last = slice((cycles - 1) * period, cycles * period)
    current, torque = triangle[last], truth['clutch1_torque_nm'][last]
    rising = phase[last] < 0.5
    # torque on the rising and falling branch at the same current, mid-range
    grid = np.linspace(0.6, 1.4, 9)
    up = np.interp(grid, current[rising], torque[rising])
    order = np.argsort(current[~rising])
    down = np.interp(grid, current[~rising][order], torque[~rising][order])
    return float(np.mean(down - up))


def test_torque_current_loop_has_width_that_changes_with_frequency():
    slow, fast = loop_width(0.2), loop_width(2.0)
    assert slow > 0.2        # N*m: a real loop, falling branch above the rising one
    assert fast > slow * 1.2  # rate dependence (and the lags) widen it


def test_torque_saturates_near_the_configured_capacity():
    p = PlantParams()
    drag = p.drag_nm + p.viscous_nm_s * p.slip_speed_rad_s
    for current in (2.0, 4.0, 10.0):
        truth = run(constant(current, 0, 3000), i_max_a=10.0, supply_voltage_v=60.0).truth
        t1 = truth['clutch1_torque_nm'][-1] - drag
        assert t1 <= p.clutch1_capacity_nm + 1e-9
    assert t1 > 0.97 * p.clutch1_capacity_nm  # 10 A: fully saturated


def test_output_never_negative_and_never_below_the_idle_drag_floor():
    rng = np.random.default_rng(3)
    commands = np.repeat(rng.uniform(-1, 3, (400, 2)), 25, axis=0)  # includes invalid values
    truth = run(commands).truth
    p = PlantParams()
    drag = p.drag_nm * np.tanh(p.slip_speed_rad_s / p.slip_smoothing_rad_s) + \
        p.viscous_nm_s * p.slip_speed_rad_s
    floor = p.gear1_ratio * drag + drag
    assert truth['output_torque_nm'].min() >= floor - 1e-9
    assert floor > 1.0  # paper_bench: 1.1 N*m, so a clip at zero would be caught
    assert truth['clutch1_coil_current_a'].max() <= p.i_max_a + 1e-12


def test_gear_outputs_scale_with_the_gear_ratios():
    p = PlantParams()
    gear1 = run(constant(1.2, 0, 1500)).truth
    gear2 = run(constant(0, 1.2, 1500)).truth
    idle = run(constant(0, 0, 1500)).truth['output_torque_nm'][-1]
    lift1 = gear1['output_torque_nm'][-1] - idle
    lift2 = gear2['output_torque_nm'][-1] - idle
    assert lift1 / lift2 == pytest.approx(
        p.gear1_ratio * p.clutch1_capacity_nm / p.clutch2_capacity_nm, rel=1e-9)
    assert gear1['output_torque_nm'][-1] == pytest.approx(
        p.gear1_ratio * gear1['clutch1_torque_nm'][-1] + gear1['clutch2_torque_nm'][-1])


def test_sensor_is_noisy_quantised_and_one_sample_late():
    trace = run(constant(1.0, 0, 3000), seed=1)
    p = PlantParams()
    lsb = 2 * p.torque_range_nm / 2**p.torque_bits
    assert np.allclose(trace.measured_torque_nm / lsb, np.round(trace.measured_torque_nm / lsb))
    settled = trace.measured_torque_nm[1000:] - trace.truth['output_torque_nm'][1000:]
    assert np.std(settled) == pytest.approx(np.hypot(p.torque_noise_nm, lsb / np.sqrt(12)),
                                            rel=0.15)
    quiet = run(constant(0, 0, 10), torque_noise_nm=0.0, current_noise_a=0.0)
    step = run(np.vstack([constant(0, 0, 5), constant(2, 0, 20)]), torque_noise_nm=0.0)
    # no reaction in the reading until two samples after the current starts to rise
    assert np.array_equal(step.measured_torque_nm[:7], quiet.measured_torque_nm[:7])


def test_same_seed_same_output_and_step_equals_batch():
    commands = np.repeat(np.random.default_rng(0).uniform(0, 2, (50, 2)), 20, axis=0)
    a, b = run(commands, seed=7), run(commands, seed=7)
    assert np.array_equal(a.measured_torque_nm, b.measured_torque_nm)
    assert not np.array_equal(a.measured_torque_nm, run(commands, seed=8).measured_torque_nm)
    plant = BenchPlant(seed=7)
    stepped = [plant.step(c) for c in commands]
    assert np.array_equal([s[1] for s in stepped], a.measured_torque_nm)
    # the node's plain-Python step and the compiled batch: the same numbers to the bit
    assert np.array_equal([s[0] for s in stepped], a.measured_current_a)
    for name, values in a.truth.items():
        assert np.array_equal([s[2][name] for s in stepped], values), name


def test_steps_and_batches_interleave_on_one_random_stream():
    """step() draws its noise in blocks ahead; simulate() takes what is left of one first."""
    commands = np.repeat(np.random.default_rng(1).uniform(0, 2, (100, 2)), 10, axis=0)
    whole = run(commands, seed=3)
    plant = BenchPlant(seed=3)
    torque = [plant.step(c)[1] for c in commands[:5]]
    torque += list(plant.simulate(commands[5:300]).measured_torque_nm)  # within the block
    torque += [plant.step(c)[1] for c in commands[300:310]]
    torque += list(plant.simulate(commands[310:900]).measured_torque_nm)  # past it
    torque += [plant.step(c)[1] for c in commands[900:]]
    assert plant.step_index == len(commands)
    assert np.array_equal(torque, whole.measured_torque_nm)
    plant.reset()
    assert np.array_equal([plant.step(c)[1] for c in commands[:20]],
                          whole.measured_torque_nm[:20])


def test_bad_parameters_are_named(tmp_path):
    with pytest.raises(ParameterError, match='physics.coil_inductance_h: must be positive'):
        PlantParams(coil_inductance_h=0.0)
    with pytest.raises(ParameterError, match='bouc_wen_gamma_per_a: must be below'):
        PlantParams(bouc_wen_gamma_per_a=12.0)
    (tmp_path / 'plant.yaml').write_text('/**:\n  ros__parameters:\n    physics:\n      imax: 2\n')
    with pytest.raises(ParameterError,
                       match=r"plant\.yaml: unknown physics parameter\(s\) \['imax'\]"):
        PlantParams.from_yaml(tmp_path / 'plant.yaml')


def test_shipped_config_matches_the_defaults():
    from pathlib import Path

    config = Path(__file__).resolve().parents[2] / 'config' / 'plant.yaml'
    assert PlantParams.from_yaml(config) == PlantParams()


def test_every_physics_value_has_a_description_of_its_own():
    """#13 item 10: the plant's descriptors said only 'bench physics: NAME'."""
    from dataclasses import fields

    from mrfdct_ros.plant.params import PHYSICS_DESCRIPTIONS, PlantParams

    names = [f.name for f in fields(PlantParams)]
    assert sorted(PHYSICS_DESCRIPTIONS) == sorted(names)
    texts = list(PHYSICS_DESCRIPTIONS.values())
    assert len(set(texts)) == len(texts) and all(len(t) > 15 for t in texts)
