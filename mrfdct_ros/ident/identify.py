"""Fit a model from segments of data and validate it on held-out segments."""

from __future__ import annotations

import copy
import uuid
import warnings

import numpy as np

from mrfdct_ros.ident import features as feat
from mrfdct_ros.ident.dmdc import GramAccumulator, IllConditionedWarning, exact_dmdc
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.metrics import RunningMoments
from mrfdct_ros.ident.model import LinearModel, assemble_state_space
from mrfdct_ros.ident.spec import ModelSpec

__all__ = ['NOISE_ONLY_RATIO', 'fit_model', 'inverse_spec']

# An input whose spread is below this many times its sample-to-sample noise carries no
# excitation (white noise: 1); the excitation current of the shipped experiments is about 24
# at 1 kHz, the measured torque about 55.
NOISE_ONLY_RATIO = 3.0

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


def _fill_lifted_scales(spec: ModelSpec, segments: list, block: int) -> ModelSpec:
    """Fix the lifted observables' scales from the training data (stored in the model)."""
    if spec.structure != 'lifted':
        return spec
    spec = copy.deepcopy(spec)
    for i in spec.inputs:
        peak, rates = 0.0, RunningMoments()
        for segment in segments:
            for lo in range(0, max(len(segment) - 1, 1), block):
                # one sample of overlap so that no difference is lost between blocks
                values = segment.slice(lo, lo + block + 1).channel(i.channel)
                peak = max(peak, float(np.max(np.abs(values), initial=0.0)))
                rates.add(np.diff(values) / segment.dt_s)
        spec.lifted.scale.setdefault(i.channel, peak or 1.0)
        spread = float(np.sqrt(rates.variance[0])) if rates.count else 0.0
        spec.lifted.rate_scale.setdefault(i.channel, spread or 1.0)
    return spec


def _check_segments(spec: ModelSpec, segments: list, role: str) -> None:
    for segment in segments:
        if abs(segment.dt_s - spec.dt_s) > 1e-9 * spec.dt_s:
            raise IdentificationError(
                f'{role} segment {segment.name}: sample time {segment.dt_s} s differs from the '
                f"spec's dt_s {spec.dt_s} s")


def _usable(spec: ModelSpec, segments) -> tuple[list, list[str]]:
    """The segments long enough to use, and a note for each one dropped."""
    kept, dropped = [], []
    for segment in segments:
        need = feat.min_segment_samples(spec, segment.dt_s)
        if len(segment) >= need:
            kept.append(segment)
        else:
            dropped.append(f'segment {segment.name}: {len(segment)} samples, fewer than the '
                           f'{need} one needs (derivative window and lags)')
    return kept, dropped


class _Regression:
    """What the fit needs from the training data, gathered block by block.

    The streaming solver keeps one GramAccumulator per regime (their sum is the global
    one), so memory does not grow with the data; the SVD solver keeps every snapshot.
    Feature ranges are kept for the excitation check.
    """

    def __init__(self, spec: ModelSpec):
        self.spec = spec
        self.sizes = (len(feat.state_names(spec)), len(feat.feature_names(spec)),
                      len(spec.states))
        self.grams = [GramAccumulator(*self.sizes) for _ in range(feat.n_regimes(spec))]
        self.snapshots: list[tuple[np.ndarray, ...]] = []
        q = self.sizes[1]
        self.low, self.high, self.first = np.full(q, np.inf), np.full(q, -np.inf), None
        # each input's own values and sample-to-sample steps, for the noise check
        names = feat.feature_names(spec)
        self.raw_rows = {i.channel: names.index(i.channel) for i in spec.inputs
                         if i.channel in names}
        self.values = RunningMoments(len(self.raw_rows))
        self.steps = RunningMoments(len(self.raw_rows))

    def add(self, features: feat.Features) -> None:
        if features.f.shape[1]:
            self.low = np.minimum(self.low, features.f.min(axis=1))
            self.high = np.maximum(self.high, features.f.max(axis=1))
            if self.first is None:
                self.first = features.f[:, 0].copy()
            raw = features.f[list(self.raw_rows.values())]
            self.values.add(raw)
            self.steps.add(np.diff(raw, axis=1))
        x, xp, u = feat.snapshot_matrices(features, self.spec)
        regime = features.regime[feat.pair_indices(features, self.spec)]
        if self.spec.solver != 'streaming':
            self.snapshots.append((x, xp, u, regime))
            return
        if len(self.grams) == 1:
            self.grams[0].add(x, xp, u)
            return
        for index, gram in enumerate(self.grams):
            mask = regime == index
            gram.add(x[:, mask], xp[:, mask], u[:, mask])

    def check_excitation(self) -> None:
        names = feat.feature_names(self.spec)
        for j, name in enumerate(names):
            size = max(1.0, abs(self.low[j]), abs(self.high[j]))
            if name != '1' and self.high[j] - self.low[j] <= 1e-12 * size:
                raise IdentificationError(
                    f'model spec {self.spec.name!r}: input {name!r} never varies in the '
                    f'training data (constant {self.first[j]:.6g}); DMDc cannot identify '
                    'its effect')
        if self.values.count < 2 or self.steps.count < 2:
            return
        # White noise has a spread of 1 / sqrt(2) of its steps; a signal that excites the
        # system moves slowly against the sample rate, far more than its steps.
        spread, noise = np.sqrt(self.values.variance), np.sqrt(self.steps.variance / 2)
        for (channel, _), s_j, n_j in zip(self.raw_rows.items(), spread, noise, strict=True):
            if n_j > 0 and s_j < NOISE_ONLY_RATIO * n_j:
                raise IdentificationError(
                    f'model spec {self.spec.name!r}: input {channel!r} is only noise in the '
                    f'training data: its spread (std {s_j:.3g}) is {s_j / n_j:.2f} times its '
                    f'sample-to-sample noise ({n_j:.3g}), below {NOISE_ONLY_RATIO:g}; drop it '
                    'from the spec or record data that excites it')

    def solve(self, regime: int | None):
        """(DmdcResult, pairs used) for one regime, or for all the data."""
        spec = self.spec
        options = dict(rank_omega=spec.rank_omega, rank_output=spec.rank_output,
                       energy_omega=spec.energy_omega, energy_output=spec.energy_output)
        if spec.solver == 'streaming':
            if regime is not None:
                gram = self.grams[regime]
            else:
                gram = GramAccumulator(*self.sizes)
                for part in self.grams:
                    gram.merge(part)
            return gram.solve(**options), gram.count
        masks = [slice(None) if regime is None else r == regime for *_, r in self.snapshots]
        x, xp, u = (np.hstack([p[i][:, m] for p, m in zip(self.snapshots, masks, strict=True)])
                    for i in range(3))
        return exact_dmdc(x, xp, u, **options), x.shape[1]


def fit_model(spec: ModelSpec, train: list, validate: list = (),
              provenance: dict | None = None, model_id: str | None = None,
              block_pairs: int = feat.BLOCK_PAIRS) -> LinearModel:
    """Identify a model of the spec's structure from training segments.

    Segments may be Segments or StoredSegments of any length: the data are read, turned
    into features and accumulated block_pairs snapshot pairs at a time, so with the
    streaming solver (the default) memory does not grow with the data. Metrics are computed
    on every training and validation segment in free run. Refuses (IdentificationError) too
    little data, rank settings the data cannot support, NaN/inf, constant inputs and
    (unless spec.allow_unstable) a spectral radius >= 1.
    """
    if not train:
        raise IdentificationError(f'model spec {spec.name!r}: no training segments')
    _check_segments(spec, train, 'training')
    _check_segments(spec, validate, 'validation')
    train, dropped = _usable(spec, train)
    validate, dropped_validation = _usable(spec, validate)
    dropped += dropped_validation
    if not train:
        raise IdentificationError(f'model spec {spec.name!r}: every training segment is too '
                                  f'short: {"; ".join(dropped)}')
    if dropped:
        provenance = {**(provenance or {}), 'dropped_segments': dropped}
    spec = _fill_lifted_scales(spec, train, block_pairs)
    n_regressors = len(feat.state_names(spec)) + len(feat.feature_names(spec))
    needed = spec.min_samples_per_regressor * n_regressors
    regression = _Regression(spec)
    for segment in train:
        for features, _, _ in feat.feature_blocks(segment, spec, block_pairs):
            regression.add(features)
    pairs = sum(feat.pair_count(spec, s) for s in train)
    if pairs < needed:
        raise IdentificationError(
            f'model spec {spec.name!r}: {pairs} snapshot pairs in {len(train)} training '
            f'segment(s); {n_regressors} regressors need at least {needed}')
    regression.check_excitation()

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', IllConditionedWarning)
        result, _ = regression.solve(None)
        a, b, c, d = assemble_state_space(result.a, result.b, spec)
        bank, notes = [], []
        if spec.structure == 'local_bank':
            for regime in range(feat.n_regimes(spec)):
                try:
                    local, count = regression.solve(regime)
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
    model.fits = [model.evaluate(s, block_pairs) for s in list(train) + list(validate)]
    return model
