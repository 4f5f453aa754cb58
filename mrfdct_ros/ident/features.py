"""From a segment and a spec to model features and DMDc snapshot matrices.

Feature rows (the model's inputs f_k): for each input channel its chosen derivatives, then
(structure 'lifted') nonlinear observables, then (bias) a constant 1. The state is
s_k = [y_k, ..., y_{k-d}, f_{k-1}, ..., f_{k-m}] for d state delays and m input delays, so a
delay-embedded model keeps a plain (A, B, C, D) form. Snapshot pairs never straddle segments.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.signals import Segment, check_finite, derivative, savgol_window
from mrfdct_ros.ident.spec import ModelSpec

__all__ = ['BLOCK_PAIRS', 'Features', 'compute_features', 'feature_blocks', 'feature_names',
           'feature_offset', 'features_at', 'lagged_features', 'lags', 'n_regimes', 'pair_count',
           'pair_indices', 'regimes', 'snapshot_matrices', 'state_at', 'state_names']

BLOCK_PAIRS = 65536  # snapshot pairs per block: bounds the working memory of a long segment

_ORDER_PREFIX = {0: '', 1: 'd/dt ', 2: 'd2/dt2 ', 3: 'd3/dt3 '}


@dataclass
class Features:
    """Outputs y (n_y x N) and features f (q x N) of one segment, trimmed to valid samples."""

    segment: str
    y: np.ndarray
    f: np.ndarray
    regime: np.ndarray   # int per sample (zeros unless structure is local_bank)
    start: int           # index in the segment of column 0 (causal derivatives drop some)


def feature_names(spec: ModelSpec) -> list[str]:
    """Names of the feature rows, in order."""
    names = [f'{_ORDER_PREFIX[d]}{i.channel}' for i in spec.inputs for d in i.derivatives]
    if spec.structure == 'lifted':
        for i in spec.inputs:
            for observable in spec.lifted.observables:
                names.append(f'{observable}({i.channel})')
    if spec.bias:
        names.append('1')
    return names


def state_names(spec: ModelSpec) -> list[str]:
    """Names of the state vector entries (outputs, their delays, lagged features)."""
    names = list(spec.states)
    names += [f'{s}[k-{j}]' for j in range(1, spec.state_delays + 1) for s in spec.states]
    lagged = lagged_features(spec)
    names += [f'{f}[k-{j}]' for j in range(1, spec.input_delays + 1) for f in lagged]
    return names


def lagged_features(spec: ModelSpec) -> list[str]:
    """Features whose past values enter the state (all but the constant bias row)."""
    return [f for f in feature_names(spec) if f != '1']


def compute_features(segment: Segment, spec: ModelSpec) -> Features:
    """Outputs, features and regimes of a segment; raises on NaN/inf or a missing channel."""
    check_finite(segment, list(spec.states) + [i.channel for i in spec.inputs])
    window = savgol_window(spec.derivative.window_s, segment.dt_s, spec.derivative.polyorder)
    cache: dict[tuple[str, int], np.ndarray] = {}

    def deriv(channel, order):
        key = (channel, order)
        if key not in cache:
            try:
                cache[key] = derivative(segment.channel(channel), order, segment.dt_s, window,
                                        spec.derivative.polyorder, spec.derivative.causal)
            except IdentificationError as exc:
                raise IdentificationError(f'segment {segment.name}: {exc}') from None
        return cache[key]

    n = len(segment)
    f = np.vstack(_rows(spec, deriv, np.ones(n)))
    y = np.vstack([segment.channel(s) for s in spec.states])
    regime = regimes(spec, deriv) if spec.structure == 'local_bank' else np.zeros(n, int)
    start = feature_offset(spec, segment.dt_s)
    return Features(segment.name, y[:, start:], f[:, start:], regime[start:], start)


def feature_offset(spec: ModelSpec, dt_s: float) -> int:
    """Samples at the start of a segment without features (causal derivatives need a window)."""
    if not spec.derivative.causal or max(max(i.derivatives) for i in spec.inputs) == 0:
        return 0
    return savgol_window(spec.derivative.window_s, dt_s, spec.derivative.polyorder) - 1


def min_segment_samples(spec: ModelSpec, dt_s: float) -> int:
    """Shortest segment that gives one snapshot pair (and fits the derivative window)."""
    window = savgol_window(spec.derivative.window_s, dt_s, spec.derivative.polyorder) \
        if max(max(i.derivatives) for i in spec.inputs) > 0 else 1
    return max(window, feature_offset(spec, dt_s) + lags(spec) + 2)


def pair_count(spec: ModelSpec, segment) -> int:
    """Snapshot pairs a segment of this length gives."""
    return max(len(segment) - feature_offset(spec, segment.dt_s) - 1 - lags(spec), 0)


def feature_blocks(segment, spec: ModelSpec, block_pairs: int = BLOCK_PAIRS
                   ) -> Iterator[tuple[Features, int, int]]:
    """Features of a segment a block of snapshot pairs at a time: (features, a, b).

    segment is a Segment or anything with len(), dt_s, name and slice(start, stop) (e.g. a
    StoredSegment). The features are columns [a - lags, b + 1) of the whole segment's, so
    snapshot_matrices of them are the pairs k in [a, b). Each block is computed from a slice
    with a derivative window of margin on both sides, so its values are those of
    compute_features on the whole segment. At least one block comes, so that bad data is
    always reported.
    """
    window = savgol_window(spec.derivative.window_s, segment.dt_s, spec.derivative.polyorder)
    offset, history, n = feature_offset(spec, segment.dt_s), lags(spec), len(segment)
    n_features = n - offset
    stop = max(n_features - 1, history)
    bounds = [(a, min(a + block_pairs, stop)) for a in range(history, stop, block_pairs)]
    for a, b in bounds or [(history, history)]:
        first, last = a - history, min(b + 1, max(n_features, 0))
        lo = max(first + offset - window, 0)
        part = compute_features(segment.slice(lo, min(last + offset + window, n)), spec)
        c0 = first + offset - lo - part.start
        c1 = c0 + max(last - first, 0)
        yield (Features(segment.name, part.y[:, c0:c1], part.f[:, c0:c1],
                        part.regime[c0:c1], first + offset), a, b)


def features_at(spec: ModelSpec, values: dict[str, tuple[float, ...]]) -> tuple[np.ndarray, int]:
    """Features and regime of one sample from each input channel's (value, d/dt, d2/dt2).

    The online counterpart of compute_features, for a controller that has analytic
    derivatives (e.g. of a torque reference).
    """
    def order(channel, k):
        try:
            return float(values[channel][k])
        except (KeyError, IndexError):
            raise IdentificationError(
                f'model spec {spec.name!r}: needs derivative {k} of {channel!r}') from None

    row = np.array([float(v) for v in _rows(spec, order, 1.0)])
    regime = int(regimes(spec, order)) if spec.structure == 'local_bank' else 0
    return row, regime


def _rows(spec: ModelSpec, deriv, ones) -> list:
    """Feature rows from deriv(channel, order), arrays (a segment) or floats (one sample)."""
    rows = [deriv(i.channel, d) for i in spec.inputs for d in i.derivatives]
    if spec.structure == 'lifted':
        for i in spec.inputs:
            value, rate = deriv(i.channel, 0), deriv(i.channel, 1)
            scale = spec.lifted.scale.get(i.channel, 1.0)
            rate_scale = spec.lifted.rate_scale.get(i.channel, 1.0)
            rows += [_observable(o, value, rate, scale, rate_scale)
                     for o in spec.lifted.observables]
    if spec.bias:
        rows.append(ones)
    return rows


def _observable(name, value, rate, scale, rate_scale):
    if name == 'tanh':
        return np.tanh(value / scale)
    if name == 'direction':
        return np.tanh(rate / rate_scale)
    if name == 'direction_product':
        return value * np.tanh(rate / rate_scale)
    if name == 'abs_rate':
        return np.abs(rate)
    return value**2  # 'square'


def regimes(spec: ModelSpec, deriv) -> np.ndarray:
    """Local-bank regime per sample: level bin of the schedule channel, then direction."""
    bank = spec.local_bank
    level = np.digitize(deriv(bank.schedule_channel, 0), bank.edges)
    if not bank.split_direction:
        return level
    falling = np.asarray(deriv(bank.schedule_channel, 1) < -bank.rate_deadband)
    return 2 * level + falling.astype(int)


def n_regimes(spec: ModelSpec) -> int:
    """How many local models a local_bank spec has (1 otherwise)."""
    if spec.structure != 'local_bank':
        return 1
    return (len(spec.local_bank.edges) + 1) * (2 if spec.local_bank.split_direction else 1)


def lags(spec: ModelSpec) -> int:
    """Samples of history the state needs before the first snapshot."""
    return max(spec.state_delays, spec.input_delays)


def state_at(features: Features, spec: ModelSpec, k: np.ndarray) -> np.ndarray:
    """State vectors s_k (columns) at sample indices k of the features."""
    blocks = [features.y[:, k - j] for j in range(spec.state_delays + 1)]
    n_lagged = len(lagged_features(spec))
    blocks += [features.f[:n_lagged, k - j] for j in range(1, spec.input_delays + 1)]
    return np.vstack(blocks)


def snapshot_matrices(features: Features, spec: ModelSpec, regime: int | None = None):
    """(X, X'_newest, U) for the pairs (k, k+1) inside one segment.

    X' holds only the newest output block y_{k+1}; the delay rows of the state follow from
    the shift structure. With regime set, only pairs starting in that regime are returned.
    """
    k = pair_indices(features, spec, regime)
    return state_at(features, spec, k), features.y[:, k + 1], features.f[:, k]


def pair_indices(features: Features, spec: ModelSpec, regime: int | None = None) -> np.ndarray:
    """Column k of each snapshot pair (k, k+1), only those starting in regime if it is set."""
    k = np.arange(lags(spec), features.y.shape[1] - 1)
    return k if regime is None else k[features.regime[k] == regime]
