"""Inverse models of the simulated bench, identified from batch-simulated excitation runs."""

from pathlib import Path

import numpy as np

from mrfdct_ros.ident import Segment, fit_model
from mrfdct_ros.ident.excitation import excitation_current
from mrfdct_ros.ident.spec import load_specs
from mrfdct_ros.plant import BenchPlant

REPO = Path(__file__).resolve().parents[2]


def excitation_segment(gear, duration_s=60.0, seed=1):
    current = excitation_current(duration_s, seed=gear)
    zero = np.zeros_like(current)
    trace = BenchPlant(seed=seed).simulate(
        np.c_[current, zero] if gear == 1 else np.c_[zero, current])
    return Segment(f'gear{gear}_excitation', 0.001, {
        'clutch1_current_a': trace.measured_current_a[:, 0],
        'clutch2_current_a': trace.measured_current_a[:, 1],
        'output_torque_nm': trace.measured_torque_nm})


def inverse_models(directory=None):
    """{gear: LinearModel} with the config's best inverse structure; saved if directory."""
    specs = load_specs(REPO / 'config' / 'data' / 'model_specs.yaml')
    models = {}
    for gear in (1, 2):
        model = fit_model(specs[f'gear{gear}_inverse_best'], [excitation_segment(gear)],
                          model_id=f'gear{gear}_inverse_test')
        if directory is not None:
            model.save(Path(directory) / f'gear{gear}_inverse.yaml')
        models[gear] = model
    return models
