"""Forward and inverse models of a nonlinear hysteretic system, validated on held-out sines.

Training: 40 s of smoothed random levels plus a chirp. Held out: sines whose frequency,
amplitude and bias all differ from anything the training data dwelt on. Free-run fit only.
"""

import numpy as np
import pytest
from helpers import hysteretic_system as hs

from mrfdct_ros.ident import ModelSpec, fit_model, inverse_spec

HELD_OUT = [(0.5, 1.5, 0.2), (1.0, 1.2, 0.5), (2.0, 1.0, 0.3), (3.0, 1.6, 0.1)]
BASE = dict(name='g1', states=['torque_nm'],
            inputs=[{'channel': 'current_a', 'derivatives': [0, 1, 2]}],
            local_bank={'schedule_channel': 'current_a', 'edges': [0.6, 1.2]})
# Stated floors (free-run NRMSE fit %, every held-out sine). Measured on this system:
# forward dmdc 67-78, lifted 87-91, local_bank 91-94; inverse (2 state delays) dmdc 49-64,
# lifted 80-85, local_bank 74-75. The best structure is selectable by the spec's structure key.
FORWARD_FLOOR = {'dmdc': 60.0, 'lifted': 85.0, 'local_bank': 88.0}
INVERSE_FLOOR = {'dmdc': 40.0, 'lifted': 75.0, 'local_bank': 68.0}


@pytest.fixture(scope='module')
def data():
    train = [hs.segment('excitation', hs.excitation_current(), noise_nm=0.1)]
    validate = [hs.segment(f'sine_{f}hz_a{a}_b{b}', hs.sine_current(f, a, b), held_out=True,
                           noise_nm=0.1, seed=i) for i, (f, a, b) in enumerate(HELD_OUT)]
    return train, validate


def held_out_fits(model):
    return np.array([f['fit_percent'] for f in model.fits if f['held_out']])


@pytest.mark.parametrize('structure', ['dmdc', 'lifted', 'local_bank'])
def test_forward_model_free_run_fit_on_held_out_sines(data, structure):
    model = fit_model(ModelSpec(**BASE, structure=structure), *data)
    fits = held_out_fits(model)
    assert len(fits) == len(HELD_OUT)
    assert fits.min() > FORWARD_FLOOR[structure], fits


@pytest.mark.parametrize('structure', ['dmdc', 'lifted', 'local_bank'])
def test_inverse_model_free_run_fit_on_held_out_sines(data, structure):
    forward = ModelSpec(**BASE, structure=structure, state_delays=2)
    model = fit_model(inverse_spec(forward), *data)
    assert model.spec.direction == 'inverse'
    assert model.output_names == ['current_a']
    assert model.input_names[:3] == ['torque_nm', 'd/dt torque_nm', 'd2/dt2 torque_nm']
    assert held_out_fits(model).min() > INVERSE_FLOOR[structure], held_out_fits(model)


def test_richer_structures_beat_the_paper_structure_on_held_out_data(data):
    fits = {s: held_out_fits(fit_model(ModelSpec(**BASE, structure=s), *data)).mean()
            for s in ('dmdc', 'lifted', 'local_bank')}
    assert fits['lifted'] > fits['dmdc'] + 10
    assert fits['local_bank'] > fits['dmdc'] + 10


def test_svd_and_streaming_solvers_give_the_same_model(data):
    svd = fit_model(ModelSpec(**BASE, solver='svd'), *data)
    streaming = fit_model(ModelSpec(**BASE, solver='streaming'), *data)
    assert np.allclose(svd.a, streaming.a, rtol=1e-9, atol=1e-12)
    assert np.allclose(svd.b, streaming.b, rtol=1e-9, atol=1e-12)
