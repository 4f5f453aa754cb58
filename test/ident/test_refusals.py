"""Every refusal of identification, with the message that names the problem."""

import numpy as np
import pytest
from helpers import hysteretic_system as hs

from mrfdct_ros.ident import IdentificationError, ModelSpec, Segment, fit_model

DT = 0.001
SPEC = dict(name='g1', states=['torque_nm'],
            inputs=[{'channel': 'current_a', 'derivatives': [0, 1, 2]}])


def excitation(n=5000):
    return hs.segment('exc', hs.excitation_current(n * DT), noise_nm=0.05)


def test_too_few_samples_for_the_structure():
    with pytest.raises(IdentificationError,
                       match=r'snapshot pairs .*5 regressors need at least 50'):
        fit_model(ModelSpec(**SPEC), [excitation(40)])


def test_a_segment_too_short_to_use_is_dropped_and_reported():
    """A 10-sample island between two dropouts: dropped, the rest identifies."""
    whole = excitation(8000)
    first, island, last = (whole.slice(0, 4000, 'run#0'), whole.slice(4100, 4110, 'run#1'),
                           whole.slice(4200, 8000, 'run#2'))
    model = fit_model(ModelSpec(**SPEC), [first, island, last])
    assert model.provenance['dropped_segments'] == [
        'segment run#1: 10 samples, fewer than the 25 one needs (derivative window and lags)']
    assert [f['segment'] for f in model.fits] == ['run#0', 'run#2']
    clean = fit_model(ModelSpec(**SPEC), [first, last])
    assert np.array_equal(model.a, clean.a) and 'dropped_segments' not in clean.provenance
    with pytest.raises(IdentificationError,
                       match=r"'g1': every training segment is too short: segment run#1: 10 "):
        fit_model(ModelSpec(**SPEC), [island])


def test_an_input_that_is_only_noise_is_refused_with_the_figure():
    """An idle clutch's measured current (15 mA of sensor noise) as a second input."""
    segment = excitation()
    rng = np.random.default_rng(7)
    segment.channels['idle_a'] = 0.015 * rng.standard_normal(len(segment))
    spec = dict(SPEC, inputs=SPEC['inputs'] + [{'channel': 'idle_a'}])
    with pytest.raises(IdentificationError,
                       match=r"input 'idle_a' is only noise in the training data: its spread "
                             r'\(std 0\.01[45]\d*\) is 1\.\d\d times its sample-to-sample noise '
                             r'\(0\.01[45]\d*\), below 3'):
        fit_model(ModelSpec(**spec), [segment])
    # the same noise on a slow excitation of that input: accepted
    t = np.arange(len(segment)) * DT
    segment.channels['idle_a'] += 0.3 * np.sin(2 * np.pi * 1.7 * t)
    fit_model(ModelSpec(**spec), [segment])


def test_rank_larger_than_the_data_allows():
    with pytest.raises(IdentificationError, match=r'Omega rank 7 is outside 1\.\.5'):
        fit_model(ModelSpec(**SPEC, solver='svd', rank_omega=7), [excitation()])


def test_nan_in_the_data_names_channel_and_index():
    segment = excitation()
    segment.channels['torque_nm'][1234] = np.nan
    with pytest.raises(IdentificationError,
                       match=r"segment exc: channel 'torque_nm' has a non-finite sample at "
                             r'index 1234 \(t = 1\.234 s\)'):
        fit_model(ModelSpec(**SPEC), [segment])


def test_unstable_model_is_refused_unless_allowed():
    # A pure integrator: T[k+1] = T[k] + 0.01 I[k] identifies with spectral radius 1.
    current = hs.excitation_current(5.0)
    torque = np.cumsum(np.r_[0.0, 0.01 * current[:-1]])
    segment = Segment('integrator', DT, {'current_a': current, 'torque_nm': torque})
    spec = dict(name='int', states=['torque_nm'],
                inputs=[{'channel': 'current_a', 'derivatives': [0]}], bias=False)
    with pytest.raises(IdentificationError, match=r'not stable \(spectral radius 1\.0000'):
        fit_model(ModelSpec(**spec), [segment])
    model = fit_model(ModelSpec(**spec, allow_unstable=True), [segment])
    assert model.spectral_radius == pytest.approx(1.0, abs=1e-9)


def test_input_that_never_varies():
    segment = excitation()
    segment.channels['current_a'][:] = 1.5
    with pytest.raises(IdentificationError,
                       match=r"input 'current_a' never varies in the training data"):
        fit_model(ModelSpec(**SPEC), [segment])


def test_missing_channel_and_bad_spec_keys():
    with pytest.raises(IdentificationError, match=r"no channel 'clutch2_current_a'"):
        fit_model(ModelSpec(name='x', states=['torque_nm'],
                            inputs=[{'channel': 'clutch2_current_a'}]), [excitation()])
    with pytest.raises(IdentificationError, match=r"unknown key\(s\) \['bais'\]"):
        ModelSpec.from_dict({'name': 'x', 'bais': True})
    with pytest.raises(IdentificationError, match=r"structure: 'koopman' is not one of"):
        ModelSpec(**SPEC, structure='koopman')


def test_sample_time_mismatch_is_refused():
    segment = excitation()
    segment.dt_s = 0.002
    with pytest.raises(IdentificationError, match=r'sample time 0\.002 s differs'):
        fit_model(ModelSpec(**SPEC), [segment])


def test_shipped_model_specs_load(tmp_path):
    from pathlib import Path

    from mrfdct_ros.ident.spec import load_specs

    specs = load_specs(Path(__file__).resolve().parents[2] / 'config' / 'data' /
                       'model_specs.yaml')
    assert {'gear1_forward_paper', 'gear1_forward_best', 'gear1_inverse_best',
            'gear2_forward_paper', 'gear2_forward_best', 'gear2_inverse_best'} <= set(specs)
    assert specs['gear2_inverse_best'].states == ['clutch2_current_a']
    paper = specs['gear1_forward_paper']
    assert paper.structure == 'dmdc' and not paper.bias
    (tmp_path / 'specs.yaml').write_text('g1:\n  structure: koopman\n  inputs: [{channel: i}]\n')
    with pytest.raises(IdentificationError, match=r"specs\.yaml: g1: .*structure: 'koopman'"):
        load_specs(tmp_path / 'specs.yaml')


@pytest.mark.parametrize(('fields', 'message'), [
    ({'nope': '/bench/torque_reference:clutch1_torque_nm'}, r'fields\.nope: not a channel'),
    ({'clutch1_torque_nm': 'torque_reference.clutch1_torque_nm'},
     r'fields\.clutch1_torque_nm: .* is not "/topic:field"'),
    ({'clutch1_torque_nm': '/:clutch1_torque_nm'}, r'is not "/topic:field"'),
])
def test_a_spec_field_path_names_its_channel_and_a_topic(fields, message):
    spec = {'states': ['clutch1_current_a'], 'inputs': [{'channel': 'clutch1_torque_nm'}]}
    with pytest.raises(IdentificationError, match=message):
        ModelSpec(**spec, fields=fields)


def test_a_spec_reads_its_channels_from_the_measurement_unless_its_fields_say_otherwise():
    spec = ModelSpec(states=['clutch1_current_a'], inputs=[{'channel': 'clutch1_torque_nm'}],
                     fields={'clutch1_torque_nm': '/bench/torque_reference:clutch1_torque_nm'})
    assert spec.field_paths() == {
        'clutch1_current_a': '/bench/measurement:clutch1_current_a',
        'clutch1_torque_nm': '/bench/torque_reference:clutch1_torque_nm'}
