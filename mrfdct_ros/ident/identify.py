"""Fit a model from segments of data and validate it on held-out segments."""

from __future__ import annotations

import copy
import uuid
import warnings

import numpy as np

from mrfdct_ros.ident import features as feat
from mrfdct_ros.ident.dmdc import GramAccumulator, IllConditionedWarning, exact_dmdc
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.model import LinearModel, assemble_state_space
from mrfdct_ros.ident.signals import Segment
from mrfdct_ros.ident.spec import ModelSpec

__all__ = ['fit_model', 'inverse_spec']

CHUNK = 200_000  # snapshot columns per Gram update: bounds the working memory


def inverse_spec(forward: ModelSpec, name: str | None = None) -> ModelSpec:
    """The inverse of a forward spec: states = the input channels, inputs = the states.

    Derivative orders of the forward inputs are reused for the new inputs (the paper's
    inverse model takes T, dT/dt, d2T/dt2 and returns I).
    """
    data = forward.to_dict()
    orders = forward.inputs[0].derivatives
    data['name'] = name or f'{forward.name}_inverse'
    data['direction'] = 'inverse' if forward.direction == 'forward' else 'forward'
    data['states'] = [i.channel for i in forward.inputs]
    data['state_units'] = [i.unit for i in forward.inputs] if all(
        i.unit for i in forward.inputs) else []
    units = forward.state_units or [''] * len(forward.states)
    data['inputs'] = [{'channel': s, 'derivatives': list(orders), 'unit': u}
                      for s, u in zip(forward.states, units, strict=True)]
    data['lifted']['scale'] = {}
    data['lifted']['rate_scale'] = {}
    if forward.structure == 'local_bank':
        data['local_bank']['schedule_channel'] = forward.states[0]
        data['local_bank']['edges'] = []
    return ModelSpec.from_dict(data)


def _fill_lifted_scales(spec: ModelSpec, segments: list[Segment]) -> ModelSpec:
    """Fix the lifted observables' scales from the training data (stored in the model)."""
    if spec.structure != 'lifted':
        return spec
    spec = copy.deepcopy(spec)
    for i in spec.inputs:
        values = np.concatenate([s.channel(i.channel) for s in segments])
        spec.lifted.scale.setdefault(i.channel, float(np.max(np.abs(values))) or 1.0)
        rates = np.concatenate([np.diff(s.channel(i.channel)) / s.dt_s for s in segments])
        spec.lifted.rate_scale.setdefault(i.channel, float(np.std(rates)) or 1.0)
    return spec


def _check_segments(spec: ModelSpec, segments: list[Segment], role: str) -> None:
    for segment in segments:
        if abs(segment.dt_s - spec.dt_s) > 1e-9 * spec.dt_s:
            raise IdentificationError(
                f'{role} segment {segment.name}: sample time {segment.dt_s} s differs from the '
                f"spec's dt_s {spec.dt_s} s")


def _solve(spec: ModelSpec, feature_sets: list[feat.Features], regime: int | None):
    n_state = len(feat.state_names(spec))
    q = len(feat.feature_names(spec))
    n_y = len(spec.states)
    options = dict(rank_omega=spec.rank_omega, rank_output=spec.rank_output,
                   energy_omega=spec.energy_omega, energy_output=spec.energy_output)
    if spec.solver == 'streaming':
        gram = GramAccumulator(n_state, q, n_y)
        for features in feature_sets:
            x, xp, u = feat.snapshot_matrices(features, spec, regime)
            for lo in range(0, x.shape[1], CHUNK):
                gram.add(x[:, lo:lo + CHUNK], xp[:, lo:lo + CHUNK], u[:, lo:lo + CHUNK])
        return gram.solve(**options), gram.count
    parts = [feat.snapshot_matrices(f, spec, regime) for f in feature_sets]
    x, xp, u = (np.hstack([p[i] for p in parts]) for i in range(3))
    return exact_dmdc(x, xp, u, **options), x.shape[1]


def _check_excitation(spec: ModelSpec, feature_sets: list[feat.Features]) -> None:
    names = feat.feature_names(spec)
    f = np.hstack([fs.f for fs in feature_sets])
    spread = np.ptp(f, axis=1)
    for name, value, row in zip(names, spread, f, strict=True):
        if name != '1' and value <= 1e-12 * max(1.0, float(np.max(np.abs(row)))):
            raise IdentificationError(
                f'model spec {spec.name!r}: input {name!r} never varies in the training data '
                f'(constant {row[0]:.6g}); DMDc cannot identify its effect')


def fit_model(spec: ModelSpec, train: list[Segment], validate: list[Segment] = (),
              provenance: dict | None = None, model_id: str | None = None) -> LinearModel:
    """Identify a model of the spec's structure from training segments.

    Metrics are computed on every training and validation segment in free run. Refuses
    (IdentificationError) too little data, rank settings the data cannot support, NaN/inf,
    constant inputs and (unless spec.allow_unstable) a spectral radius >= 1.
    """
    if not train:
        raise IdentificationError(f'model spec {spec.name!r}: no training segments')
    _check_segments(spec, train, 'training')
    _check_segments(spec, validate, 'validation')
    spec = _fill_lifted_scales(spec, train)
    feature_sets = [feat.compute_features(s, spec) for s in train]
    n_regressors = len(feat.state_names(spec)) + len(feat.feature_names(spec))
    needed = spec.min_samples_per_regressor * n_regressors
    pairs = sum(max(fs.y.shape[1] - 1 - feat.lags(spec), 0) for fs in feature_sets)
    if pairs < needed:
        raise IdentificationError(
            f'model spec {spec.name!r}: {pairs} snapshot pairs in {len(train)} training '
            f'segment(s); {n_regressors} regressors need at least {needed}')
    _check_excitation(spec, feature_sets)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', IllConditionedWarning)
        result, _ = _solve(spec, feature_sets, None)
        a, b, c, d = assemble_state_space(result.a, result.b, spec)
        bank, notes = [], []
        if spec.structure == 'local_bank':
            for regime in range(feat.n_regimes(spec)):
                try:
                    local, count = _solve(spec, feature_sets, regime)
                    local_a, local_b, _, _ = assemble_state_space(local.a, local.b, spec)
                    bank.append((local_a, local_b))
                    notes.append(f'regime {regime}: {count} pairs')
                except IdentificationError as exc:
                    # Too little data in this regime: the global model stands in for it.
                    bank.append((a, b))
                    notes.append(f'regime {regime}: global model ({exc})')
    model = LinearModel(spec=spec, a=a, b=b, c=c, d=d, bank=bank, bank_notes=notes,
                        model_id=model_id or f'{spec.name}-{uuid.uuid4().hex[:8]}',
                        provenance=dict(provenance or {}))
    for warning in caught:
        model.provenance.setdefault('warnings', []).append(str(warning.message))
        warnings.warn(warning.message, stacklevel=2)
    radius = model.spectral_radius
    if radius >= 1.0 and not spec.allow_unstable:
        raise IdentificationError(
            f'model spec {spec.name!r}: identified model is not stable (spectral radius '
            f'{radius:.6f} >= 1); set allow_unstable to keep it')
    model.fits = [model.evaluate(s) for s in list(train) + list(validate)]
    return model
