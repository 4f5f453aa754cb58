"""Model object: simulation from any state, bank switching, YAML and message round trips."""

import os

import numpy as np
import pytest
from helpers import hysteretic_system as hs

from mrfdct_ros.bags import make_typestore
from mrfdct_ros.ident import (
    IdentificationError,
    LinearModel,
    ModelSpec,
    fit_model,
    simulate_linear,
)
from mrfdct_ros.ident.model_msg import model_from_msg, model_to_msg

SPEC = dict(name='g1', states=['torque_nm'], state_units=['N*m'],
            inputs=[{'channel': 'current_a', 'derivatives': [0, 1, 2], 'unit': 'A'}])


@pytest.fixture(scope='module')
def segments():
    train = [hs.segment('excitation', hs.excitation_current(20.0), noise_nm=0.1)]
    held_out = [hs.segment('sine_1hz', hs.sine_current(1.0, 1.2, 0.3), held_out=True)]
    return train, held_out


@pytest.fixture(scope='module', params=['dmdc', 'lifted', 'local_bank'])
def model(request, segments):
    spec = ModelSpec(**SPEC, structure=request.param, state_delays=1, input_delays=1,
                     local_bank={'schedule_channel': 'current_a', 'edges': [1.0]})
    return fit_model(spec, *segments, provenance={'source_bags': ['bags/x'],
                                                   'window_start_s': 1.5, 'window_end_s': 21.5})


def loop_simulation(a, b, f, x0):
    x = np.empty((a.shape[0], f.shape[1]))
    x[:, 0] = x0
    for k in range(f.shape[1] - 1):
        x[:, k + 1] = a @ x[:, k] + b @ f[:, k]
    return x


def test_modal_simulation_equals_the_recursion():
    rng = np.random.default_rng(0)
    a = np.array([[0.9, 0.2, 0.0], [-0.2, 0.9, 0.0], [0.0, 0.1, 0.5]])  # complex pair
    b = rng.standard_normal((3, 2))
    f = rng.standard_normal((2, 5000))
    x0 = rng.standard_normal(3)
    assert np.allclose(simulate_linear(a, b, f, x0), loop_simulation(a, b, f, x0),
                       rtol=1e-9, atol=1e-9)
    defective = np.array([[0.5, 1.0], [0.0, 0.5]])  # Jordan block: falls back to the loop
    assert np.allclose(simulate_linear(defective, b[:2], f, x0[:2]),
                       loop_simulation(defective, b[:2], f, x0[:2]))


def test_free_run_from_a_new_state_with_new_inputs(model):
    segment = hs.segment('new', hs.sine_current(2.0, 1.0, 0.5, duration_s=2.0))
    features = model.features(segment)
    x0 = np.full(model.a.shape[0], 0.0)
    y_hat = model.simulate(features.f, x0, features.regime)
    expected = model.c @ (loop_simulation(model.a, model.b, features.f, x0) if not model.bank
                          else _bank_loop(model, features, x0))
    assert np.allclose(y_hat, expected, rtol=1e-8, atol=1e-8)


def _bank_loop(model, features, x0):
    x = np.empty((model.a.shape[0], features.f.shape[1]))
    x[:, 0] = x0
    for k in range(features.f.shape[1] - 1):
        a, b = model.bank[features.regime[k]]
        x[:, k + 1] = a @ x[:, k] + b @ features.f[:, k]
    return x


def test_metrics_cover_training_and_held_out_segments(model):
    names = [(f['segment'], f['held_out']) for f in model.fits]
    assert names == [('excitation', False), ('sine_1hz', True)]
    for fit in model.fits:
        assert fit['one_step_fit_percent'] > fit['fit_percent']  # one-step flatters
        assert fit['rmse'] > 0 and fit['max_abs_error'] >= fit['rmse']
    assert model.spectral_radius < 1


def test_yaml_round_trip_is_bit_exact(model, tmp_path):
    path = model.save(tmp_path / 'model.yaml')
    loaded = LinearModel.load(path)
    for name in ('a', 'b', 'c', 'd'):
        assert np.array_equal(getattr(loaded, name), getattr(model, name))
    for (a1, b1), (a2, b2) in zip(loaded.bank, model.bank, strict=True):
        assert np.array_equal(a1, a2) and np.array_equal(b1, b2)
    assert loaded.to_yaml() == model.to_yaml()
    assert loaded.spec == model.spec
    assert os.listdir(tmp_path) == ['model.yaml']
    assert loaded.digest() == model.digest()  # what two demo runs compare


def test_the_digest_sees_the_last_bit_of_every_matrix(model):
    import copy

    for name in ('a', 'b', 'c', 'd'):
        changed = copy.deepcopy(model)
        matrix = getattr(changed, name)
        matrix.flat[-1] = np.nextafter(matrix.flat[-1], np.inf)
        assert changed.digest() != model.digest(), name


def test_failed_save_leaves_nothing_behind(model, tmp_path, monkeypatch):
    target = tmp_path / 'model.yaml'
    monkeypatch.setattr(LinearModel, 'to_yaml', lambda self: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        model.save(target)
    assert os.listdir(tmp_path) == []


def test_bad_model_files_are_named(tmp_path):
    (tmp_path / 'bad.yaml').write_text('format: other\n')
    with pytest.raises(IdentificationError, match=r'bad\.yaml: not a mrfdct_ros/model/v1'):
        LinearModel.load(tmp_path / 'bad.yaml')
    (tmp_path / 'broken.yaml').write_text('a: [1, 2\n')
    with pytest.raises(IdentificationError, match=r'broken\.yaml: not valid YAML'):
        LinearModel.load(tmp_path / 'broken.yaml')
    with pytest.raises(IdentificationError, match=r'missing\.yaml: cannot read'):
        LinearModel.load(tmp_path / 'missing.yaml')


def test_state_space_message_round_trip_rclpy(model):
    msg = pytest.importorskip('mrfdct_interfaces.msg')
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message

    message = model_to_msg(model, msg.StateSpaceModel, msg.ModelFit, Time)
    again = deserialize_message(serialize_message(message), msg.StateSpaceModel)
    loaded = model_from_msg(again)
    assert np.array_equal(loaded.a, model.a) and loaded.to_yaml() == model.to_yaml()
    assert again.n_states == model.a.shape[0] and again.n_inputs == model.b.shape[1]
    assert list(again.input_names) == model.input_names
    assert list(again.input_units[:3]) == ['A', 'A/s', 'A/s^2']
    assert again.window_start.sec == 1 and again.window_start.nanosec == 500_000_000
    assert [f.segment for f in again.fits] == ['excitation', 'sine_1hz']
    assert again.spectral_radius == pytest.approx(model.spectral_radius)


def test_state_space_message_round_trip_rosbags(model):
    store = make_typestore()
    types = store.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='')
    message = model_to_msg(model, types['mrfdct_interfaces/msg/StateSpaceModel'],
                           types['mrfdct_interfaces/msg/ModelFit'],
                           types['builtin_interfaces/msg/Time'], header=header)
    raw = store.serialize_cdr(message, 'mrfdct_interfaces/msg/StateSpaceModel')
    decoded = store.deserialize_cdr(raw, 'mrfdct_interfaces/msg/StateSpaceModel')
    assert model_from_msg(decoded).to_yaml() == model.to_yaml()
    decoded.a = decoded.a + np.r_[1.0, np.zeros(decoded.a.size - 1)]
    with pytest.raises(IdentificationError, match='field a disagrees with model_yaml'):
        model_from_msg(decoded)
