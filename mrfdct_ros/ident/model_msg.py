"""Convert models to and from mrfdct_interfaces/msg/StateSpaceModel.

Works with rclpy's generated class and with a rosbags typestore class alike: the message
class is passed in, so this module imports no ROS package.
"""

from __future__ import annotations

import numpy as np

from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.model import LinearModel

__all__ = ['DIRECTIONS', 'model_from_msg', 'model_to_msg']

DIRECTIONS = {'forward': 0, 'inverse': 1}
_FIT_FIELDS = ('samples', 'fit_percent', 'rmse', 'max_abs_error', 'vaf_percent',
               'one_step_fit_percent')


def _time(cls_time, seconds: float):
    sec = int(np.floor(seconds))
    return cls_time(sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def model_to_msg(model: LinearModel, msg_cls, fit_cls, time_cls, header=None):
    """Build a StateSpaceModel message (msg_cls, its ModelFit and Time classes given)."""
    spec = model.spec
    units_in = {i.channel: i.unit for i in spec.inputs}
    fits = [fit_cls(segment=str(f.get('segment', '')), samples=int(f.get('samples', 0)),
                    fit_percent=float(f['fit_percent']), rmse=float(f['rmse']),
                    max_abs_error=float(f['max_abs_error']),
                    vaf_percent=float(f['vaf_percent']),
                    one_step_fit_percent=float(f.get('one_step_fit_percent', float('nan'))),
                    held_out=bool(f.get('held_out', False))) for f in model.fits]
    provenance = model.provenance
    values = dict(
        model_id=model.model_id, gear=int(spec.gear), direction=DIRECTIONS[spec.direction],
        structure=spec.structure, dt_s=float(spec.dt_s),
        n_states=model.a.shape[0], n_inputs=model.b.shape[1], n_outputs=model.c.shape[0],
        a=model.a.ravel().astype(float), b=model.b.ravel().astype(float),
        c=model.c.ravel().astype(float), d=model.d.ravel().astype(float),
        state_names=model.state_names, state_units=_state_units(model),
        input_names=model.input_names,
        input_units=[_feature_unit(name, units_in) for name in model.input_names],
        output_names=model.output_names,
        output_units=list(spec.state_units) or [''] * len(spec.states),
        spectral_radius=model.spectral_radius, fits=fits,
        source_bags=[str(b) for b in provenance.get('source_bags', [])],
        source_topics=[str(t) for t in provenance.get('source_topics', [])],
        window_start=_time(time_cls, float(provenance.get('window_start_s', 0.0))),
        window_end=_time(time_cls, float(provenance.get('window_end_s', 0.0))),
        model_yaml=model.to_yaml())
    if header is not None:
        values['header'] = header
    return msg_cls(**values)


def _state_units(model: LinearModel) -> list[str]:
    units = list(model.spec.state_units) or [''] * len(model.spec.states)
    lookup = dict(zip(model.spec.states, units, strict=True))
    result = []
    for name in model.state_names:
        base = name.split('[')[0]
        result.append(lookup.get(base, ''))
    return result


def _feature_unit(name: str, units: dict[str, str]) -> str:
    for prefix, suffix in (('d2/dt2 ', '/s^2'), ('d/dt ', '/s'), ('d3/dt3 ', '/s^3')):
        if name.startswith(prefix):
            unit = units.get(name[len(prefix):], '')
            return f'{unit}{suffix}' if unit else ''
    if name in units:
        return units[name]
    return '1' if name == '1' else ''


def model_from_msg(message) -> LinearModel:
    """The model a StateSpaceModel message carries (its model_yaml), checked against A..D."""
    model = LinearModel.from_yaml(message.model_yaml, f'StateSpaceModel {message.model_id!r}')
    for name, matrix in (('a', model.a), ('b', model.b), ('c', model.c), ('d', model.d)):
        flat = np.asarray(getattr(message, name), dtype=float)
        if flat.shape != (matrix.size,) or not np.array_equal(flat, matrix.ravel()):
            raise IdentificationError(
                f'StateSpaceModel {message.model_id!r}: field {name} disagrees with model_yaml')
    return model
