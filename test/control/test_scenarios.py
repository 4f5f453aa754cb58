"""Scenario files: every type built segment by segment, defaults, and each refusal by name."""

import numpy as np
import pytest

from mrfdct_ros.control import references as refs
from mrfdct_ros.control.scheduler import Scenario, ScenarioError, Segment, load_scenarios

SCENARIOS = """
sine_reading: {reading}
settle_s: 0.25
scenarios:
  wave: {{type: sine, gear: 2, bias_nm: 10, amplitude_nm: 40, frequency_hz: 1.5,
          duration_s: 3, paper_rmse_nm: 2.5}}
  step_up: {{type: step, start_nm: 5, end_nm: 45, rise_s: 0.1, delay_s: 0.2, duration_s: 2}}
  step_plain: {{type: step, start_nm: 0, end_nm: 30, duration_s: 1.5}}
  ramp_down: {{type: ramp, gear: 2, start_nm: 60, end_nm: 20, rate_nm_s: 80, delay_s: 0.3,
               duration_s: 2}}
  ramp_plain: {{type: ramp, start_nm: 0, end_nm: 10, rate_nm_s: 20, duration_s: 1}}
  series: {{type: upshift_series, torques_nm: [30, 45], handover_time_s: 0.4, hold_s: 0.8,
            profile: linear}}
  series_plain: {{type: upshift_series, torques_nm: [20]}}
"""


def scenarios(tmp_path, reading='raised_cosine'):
    path = tmp_path / 'scenarios.yaml'
    path.write_text(SCENARIOS.format(reading=reading))
    return load_scenarios(path)


def plain(segment):
    """A segment as comparable values (the trajectory by its type and fields)."""
    trajectory = segment.trajectory
    return (segment.duration_s, segment.gear, type(trajectory).__name__,
            dict(vars(trajectory)), segment.shift_to, segment.handover_s, segment.profile,
            segment.label)


def expected(*segments):
    return [plain(s) for s in segments]


def test_a_sine_group_settles_at_its_start_then_plays_in_its_gear(tmp_path):
    wave = scenarios(tmp_path)['wave']
    assert (wave.name, wave.paper_rmse_nm, wave.evaluate_from_s) == ('wave', 2.5, 0.25)
    assert [plain(s) for s in wave.segments] == expected(
        Segment(0.25, 2, refs.Constant(10.0), label='settle'),
        Segment(3.0, 2, refs.RaisedCosine(10.0, 40.0, 1.5, 3.0), label='sine'))
    literal = scenarios(tmp_path, 'sine')['wave']
    assert type(literal.segments[1].trajectory) is refs.Sine
    assert wave.duration_s == pytest.approx(3.25)


def test_steps_and_ramps_with_and_without_their_defaults(tmp_path):
    built = scenarios(tmp_path)
    cases = {  # name: (gear, settle torque, the trajectory with its defaults filled in)
        'step_up': (1, 5.0, 2.0, refs.SmoothStep(5.0, 45.0, 0.1, delay_s=0.2), 'step'),
        'step_plain': (1, 0.0, 1.5, refs.SmoothStep(0.0, 30.0, 0.02, delay_s=0.5), 'step'),
        'ramp_down': (2, 60.0, 2.0, refs.Ramp(60.0, 20.0, 80.0, delay_s=0.3), 'ramp'),
        'ramp_plain': (1, 0.0, 1.0, refs.Ramp(0.0, 10.0, 20.0, delay_s=0.5), 'ramp')}
    for name, (gear, start, duration, trajectory, label) in cases.items():
        assert [plain(s) for s in built[name].segments] == expected(
            Segment(0.25, gear, refs.Constant(start), label='settle'),
            Segment(duration, gear, trajectory, label=label)), name
    for name in cases:
        assert built[name].paper_rmse_nm is None and built[name].evaluate_from_s == 0.25


def test_an_upshift_series_holds_shifts_up_holds_and_shifts_down_per_torque(tmp_path):
    built = scenarios(tmp_path)
    segments = []
    for group, torque in enumerate((30.0, 45.0), start=1):
        hold = refs.Constant(torque)
        segments += [Segment(0.8, 1, hold, label=f'group{group}:gear1'),
                     Segment(0.4, 1, hold, shift_to=2, handover_s=0.4, profile='linear',
                             label=f'group{group}:upshift'),
                     Segment(0.8, 2, hold, label=f'group{group}:gear2'),
                     Segment(0.4, 2, hold, shift_to=1, handover_s=0.4, profile='linear',
                             label=f'group{group}:downshift')]
    assert [plain(s) for s in built['series'].segments] == expected(*segments)
    assert built['series'].evaluate_from_s == 0.0 and built['series'].paper_rmse_nm is None
    hold = refs.Constant(20.0)
    assert [plain(s) for s in built['series_plain'].segments] == expected(
        Segment(1.0, 1, hold, label='group1:gear1'),
        Segment(0.3, 1, hold, shift_to=2, handover_s=0.3, profile='cosine',
                label='group1:upshift'),
        Segment(1.0, 2, hold, label='group1:gear2'),
        Segment(0.3, 2, hold, shift_to=1, handover_s=0.3, profile='cosine',
                label='group1:downshift'))


def test_the_file_defaults(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text('scenarios:\n  w: {type: sine, bias_nm: 0, amplitude_nm: 10, '
                    'frequency_hz: 1, duration_s: 1}\n')
    wave = load_scenarios(path)['w']
    assert wave.segments[0].duration_s == 1.0 and wave.evaluate_from_s == 1.0  # settle 1 s
    assert type(wave.segments[1].trajectory) is refs.RaisedCosine and wave.segments[0].gear == 1


@pytest.mark.parametrize(('text', 'message'), [
    ('scenarios: {}', 'no scenarios'),
    ('other: 1', 'no scenarios'),
    ('scenarios:\n  x: {type: wave}',
     "scenario x: type 'wave' is not 'sine', 'step', 'ramp' or 'upshift_series'"),
    ('scenarios:\n  x: {type: sine, gear: 0}', 'scenario x: gear 0 is not 1 or 2'),
    ('scenarios:\n  x: {type: sine, amplitude_nm: 1, frequency_hz: 1, duration_s: 1}',
     'scenario x: missing bias_nm'),
    ('scenarios:\n  x: {type: step, start_nm: a, end_nm: 1, duration_s: 1}',
     "scenario x: start_nm is not a number \\('a'\\)"),
    ('scenarios:\n  x: {type: ramp, start_nm: 0, end_nm: 1, duration_s: 1}',
     'scenario x: missing rate_nm_s'),
    ('scenarios:\n  x: {type: upshift_series, torques_nm: []}',
     'scenario x: torques_nm must be a non-empty list'),
    ('scenarios:\n  x: {type: upshift_series, torques_nm: 5}',
     'scenario x: torques_nm must be a non-empty list'),
    ('scenarios:\n  x: {type: upshift_series, torques_nm: [5], profile: jerk}',
     "scenario x: profile 'jerk' is not one of"),
    ('scenarios: [', 'cannot read'),
])
def test_a_bad_file_is_refused_naming_the_file_and_the_entry(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError, match=f'^{path}: {message}'):
        load_scenarios(path)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=f'^{tmp_path / "none.yaml"}: cannot read'):
        load_scenarios(tmp_path / 'none.yaml')


def test_a_scenario_samples_each_segment_from_its_own_start():
    scenario = Scenario('s', [Segment(0.5, 1, refs.Constant(10.0)),
                              Segment(1.0, 1, refs.Ramp(10.0, 30.0, 20.0))])
    value, rate, accel = scenario.sample(np.array([0.0, 0.49, 0.5, 1.0, 1.49, 1.5]))
    np.testing.assert_allclose(value[:5], [10.0, 10.0, 10.0, 20.0, 29.8])
    np.testing.assert_allclose(rate[:5], [0.0, 0.0, 0.0, 20.0, 20.0])
    np.testing.assert_allclose(accel[:5], 0.0)
    assert np.isnan(value[5]) and np.isnan(rate[5])  # past the end: no reference
