"""Identified models: state-space form, free-run simulation, YAML files.

A model is x[k+1] = A x[k] + B f[k], y[k] = C x[k] + D f[k], where f are the features the
spec defines from physical channels (see features.py). A local bank holds one (A, B) per
regime and switches between them by an exogenous schedule; C, D and the state are shared.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from mrfdct_ros.ident import features as feat
from mrfdct_ros.ident.errors import IdentificationError
from mrfdct_ros.ident.metrics import FitAccumulator
from mrfdct_ros.ident.signals import Segment
from mrfdct_ros.ident.spec import ModelSpec
from mrfdct_ros.paths import write_text_atomic

__all__ = ['FILE_FORMAT', 'LinearModel', 'assemble_state_space', 'modal_form',
           'simulate_linear']

FILE_FORMAT = 'mrfdct_ros/model/v1'
MODAL_CONDITION_LIMIT = 1e6


def assemble_state_space(a_top: np.ndarray, b_top: np.ndarray, spec: ModelSpec):
    """Full (A, B, C, D) from the fitted newest-output rows and the delay shift structure."""
    n_y = len(spec.states)
    q = b_top.shape[1]
    q_lag = len(feat.lagged_features(spec))  # the bias row (always last) is not lagged
    d, m = spec.state_delays, spec.input_delays
    n = n_y * (d + 1) + q_lag * m
    a = np.zeros((n, n))
    b = np.zeros((n, q))
    a[:n_y] = a_top
    b[:n_y] = b_top
    for j in range(1, d + 1):  # y[k-j] <- y[k-j+1]
        a[n_y * j:n_y * (j + 1), n_y * (j - 1):n_y * j] = np.eye(n_y)
    base = n_y * (d + 1)
    if m:
        b[base:base + q_lag, :q_lag] = np.eye(q_lag)  # f[k-1] <- f[k]
    for j in range(2, m + 1):                          # f[k-j] <- f[k-j+1]
        rows = slice(base + q_lag * (j - 1), base + q_lag * j)
        a[rows, base + q_lag * (j - 2):base + q_lag * (j - 1)] = np.eye(q_lag)
    c = np.zeros((n_y, n))
    c[:, :n_y] = np.eye(n_y)
    return a, b, c, np.zeros((n_y, q))


def modal_form(a: np.ndarray):
    """(eigenvalues, W, W^-1) of A = W diag(eigenvalues) W^-1, or None if W is ill-conditioned."""
    eigenvalues, w = np.linalg.eig(a)
    if np.linalg.cond(w) >= MODAL_CONDITION_LIMIT:
        return None
    return eigenvalues, w, np.linalg.inv(w)


def simulate_linear(a: np.ndarray, b: np.ndarray, f: np.ndarray, x0: np.ndarray,
                    modal=False) -> np.ndarray:
    """States x_0..x_{N-1} of x[k+1] = A x[k] + B f[k] from x_0 (f: q x N, last column unused).

    Diagonalises A and runs each mode as a first-order recursion through scipy's lfilter, so
    the sample loop runs in C; a defective or badly conditioned A falls back to a Python loop.
    modal: modal_form(a) if the caller has it (a switched model simulates many short runs).
    """
    # imported here: scipy.signal takes most of a second to import, and the 1 kHz nodes that
    # import this module never simulate, so they start that much sooner
    from scipy.signal import lfilter

    n, steps = a.shape[0], f.shape[1]
    forcing = b @ f[:, :-1] if steps > 1 else np.zeros((n, 0))
    out = np.empty((n, steps))
    out[:, 0] = x0
    if steps == 1:
        return out
    modal = modal_form(a) if modal is False else modal
    if modal is not None:
        eigenvalues, w, w_inv = modal
        z0 = w_inv @ x0
        modal_forcing = w_inv @ forcing
        z = np.empty((n, steps - 1), dtype=complex)
        for i, lam in enumerate(eigenvalues):  # loop over modes (a handful), not samples
            z[i], _ = lfilter([1.0], [1.0, -lam], modal_forcing[i], zi=[lam * z0[i]])
        out[:, 1:] = (w @ z).real
        return out
    x = np.asarray(x0, dtype=float)
    for k in range(steps - 1):
        x = a @ x + forcing[:, k]
        out[:, k + 1] = x
    return out


def _to_list(array: np.ndarray):
    return np.asarray(array, dtype=float).tolist()


@dataclass
class LinearModel:
    """An identified model with its structure, provenance and fit metrics."""

    spec: ModelSpec
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    model_id: str = ''
    bank: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    bank_notes: list[str] = field(default_factory=list)
    fits: list[dict] = field(default_factory=list)
    provenance: dict = field(default_factory=dict)
    _modal_forms: list = field(default_factory=list, init=False, repr=False, compare=False)

    @property
    def dt_s(self) -> float:
        """Sample time, s."""
        return self.spec.dt_s

    @property
    def state_names(self) -> list[str]:
        """State vector entries."""
        return feat.state_names(self.spec)

    @property
    def input_names(self) -> list[str]:
        """Feature (model input) names."""
        return feat.feature_names(self.spec)

    @property
    def output_names(self) -> list[str]:
        """Output channels."""
        return list(self.spec.states)

    def matrices(self, regime: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of one regime of a bank, or the model's own."""
        return self.bank[regime] if self.bank else (self.a, self.b)

    @property
    def spectral_radius(self) -> float:
        """Largest |eigenvalue| over the model's (and every local model's) A."""
        mats = [a for a, _ in self.bank] if self.bank else [self.a]
        return float(max(np.max(np.abs(np.linalg.eigvals(a))) for a in mats))

    def features(self, segment: Segment) -> feat.Features:
        """Model features of a segment (for a new segment with the same channels)."""
        return feat.compute_features(segment, self.spec)

    def initial_state(self, features: feat.Features) -> np.ndarray:
        """State at the first sample that has a full history."""
        return feat.state_at(features, self.spec, np.array([feat.lags(self.spec)]))[:, 0]

    def simulate(self, f: np.ndarray, x0: np.ndarray, regime: np.ndarray | None = None):
        """Free-run outputs (n_y x N) from state x0 with features f (q x N)."""
        return self.c @ self.simulate_states(f, x0, regime)

    def simulate_states(self, f: np.ndarray, x0: np.ndarray,
                        regime: np.ndarray | None = None) -> np.ndarray:
        """Free-run states x_0..x_{N-1} from state x0 with features f (q x N)."""
        if not self.bank:
            return simulate_linear(self.a, self.b, f, x0)
        regime = np.zeros(f.shape[1], int) if regime is None else regime
        # Constant-regime runs are simulated whole; the state carries over at each switch.
        switches = np.flatnonzero(np.diff(regime)) + 1
        states = np.empty((self.a.shape[0], f.shape[1]))
        x = x0
        if [id(a) for a, _ in self.bank] != [id(a) for a, _ in self._modal_forms]:
            self._modal_forms = [(a, modal_form(a)) for a, _ in self.bank]
        for lo, hi in zip(np.r_[0, switches], np.r_[switches, f.shape[1]], strict=True):
            a, b = self.bank[regime[lo]]
            # include the next column so the run's last step lands on hi
            run = simulate_linear(a, b, f[:, lo:min(hi + 1, f.shape[1])], x,
                                  self._modal_forms[regime[lo]][1])
            states[:, lo:hi] = run[:, :hi - lo]
            x = run[:, -1] if hi < f.shape[1] else x
        return states

    def _blocks(self, segment, block_pairs: int = feat.BLOCK_PAIRS, one_step: bool = True):
        """(y, free-run y_hat, y_next, one-step y_next_hat) of a segment, block by block.

        The free run starts from the measured state at the first sample with a full history
        and carries its state from block to block, so the blocks join into one free run.
        With one_step False the last two are None (not computed).
        """
        start, state = feat.lags(self.spec), None
        for features, _, _ in feat.feature_blocks(segment, self.spec, block_pairs):
            f, regime = features.f[:, start:], features.regime[start:]
            first = 0 if state is None else 1  # later blocks repeat the previous last column
            if state is None:
                state = self.initial_state(features)
            states = self.simulate_states(f, state, regime)
            state = states[:, -1] if states.shape[1] else state
            y, y_hat = features.y[:, start + first:], (self.c @ states)[:, first:]
            if not one_step:
                yield y, y_hat, None, None
                continue
            x, xp, u = feat.snapshot_matrices(features, self.spec)
            k = feat.pair_indices(features, self.spec)
            prediction = np.empty_like(xp)
            for j in range(max(len(self.bank), 1)):
                a, b = self.matrices(j)
                mask = features.regime[k] == j if self.bank else slice(None)
                prediction[:, mask] = self.c @ (a @ x[:, mask] + b @ u[:, mask])
            yield y, y_hat, xp, prediction

    def free_run(self, segment) -> tuple[np.ndarray, np.ndarray]:
        """(measured, simulated) outputs over a segment, from its measured initial state."""
        parts = list(self._blocks(segment, one_step=False))
        return (np.hstack([p[0] for p in parts]), np.hstack([p[1] for p in parts]))

    def free_run_blocks(self, segment, block_pairs: int = feat.BLOCK_PAIRS):
        """free_run a block at a time: (measured, simulated) pieces that join into it."""
        for y, y_hat, _, _ in self._blocks(segment, block_pairs, one_step=False):
            yield y, y_hat

    def one_step(self, segment) -> tuple[np.ndarray, np.ndarray]:
        """(measured, one-step-ahead predicted) outputs over a segment."""
        parts = list(self._blocks(segment))
        return (np.hstack([p[2] for p in parts]), np.hstack([p[3] for p in parts]))

    def evaluate(self, segment, block_pairs: int = feat.BLOCK_PAIRS) -> dict:
        """Free-run metrics (and one-step fit, for reference) on one segment.

        segment may be a StoredSegment of any length: it is read a block at a time.
        """
        free, one_step = FitAccumulator(), FitAccumulator()
        for y, y_hat, y_next, y_next_hat in self._blocks(segment, block_pairs):
            free.add(y, y_hat)
            one_step.add(y_next, y_next_hat)
        metrics = free.result()
        metrics['one_step_fit_percent'] = one_step.fit_percent
        metrics['segment'] = segment.name
        metrics['held_out'] = bool(segment.held_out)
        return metrics

    # --- files -----------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """Plain-data form; floats keep every bit through YAML (repr round-trips)."""
        return {
            'format': FILE_FORMAT,
            'model_id': self.model_id,
            'spec': self.spec.to_dict(),
            'state_names': self.state_names,
            'input_names': self.input_names,
            'output_names': self.output_names,
            'a': _to_list(self.a), 'b': _to_list(self.b),
            'c': _to_list(self.c), 'd': _to_list(self.d),
            'bank': [{'a': _to_list(a), 'b': _to_list(b)} for a, b in self.bank],
            'bank_notes': list(self.bank_notes),
            'spectral_radius': self.spectral_radius,
            'fits': [dict(f) for f in self.fits],
            'provenance': dict(self.provenance),
        }

    @classmethod
    def from_dict(cls, data: dict, source: str = 'model') -> LinearModel:
        """Inverse of to_dict; raises IdentificationError naming the source on bad content."""
        if not isinstance(data, dict) or data.get('format') != FILE_FORMAT:
            found = data.get('format') if isinstance(data, dict) else type(data).__name__
            raise IdentificationError(
                f'{source}: not a {FILE_FORMAT} model file (format: {found})')
        try:
            spec = ModelSpec.from_dict(data['spec'])
            model = cls(spec=spec, a=np.array(data['a'], float), b=np.array(data['b'], float),
                        c=np.array(data['c'], float), d=np.array(data['d'], float),
                        model_id=data.get('model_id', ''),
                        bank=[(np.array(m['a'], float), np.array(m['b'], float))
                              for m in data.get('bank', [])],
                        bank_notes=list(data.get('bank_notes', [])),
                        fits=list(data.get('fits', [])),
                        provenance=dict(data.get('provenance', {})))
        except KeyError as exc:
            raise IdentificationError(f'{source}: missing key {exc}') from None
        n, q = model.a.shape[0], len(model.input_names)
        if model.a.shape != (n, n) or model.b.shape != (n, q) or model.c.shape[1] != n:
            raise IdentificationError(
                f'{source}: matrix shapes A {model.a.shape}, B {model.b.shape}, '
                f'C {model.c.shape} do not fit {q} inputs')
        return model

    def to_yaml(self) -> str:
        """YAML text of the model file."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, width=100)

    @classmethod
    def from_yaml(cls, text: str, source: str = 'model') -> LinearModel:
        """Parse YAML text of a model file."""
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise IdentificationError(f'{source}: not valid YAML ({exc})') from None
        return cls.from_dict(data, source)

    def digest(self) -> str:
        """SHA-256 of the matrices (A, B, C, D and the bank's), bit for bit: equal models."""
        digest = hashlib.sha256()
        for matrix in [self.a, self.b, self.c, self.d] + [m for ab in self.bank for m in ab]:
            digest.update(np.ascontiguousarray(matrix, dtype='<f8').tobytes())
        return digest.hexdigest()

    def save(self, path: str | os.PathLike) -> Path:
        """Write atomically: a temporary file in the same folder renamed into place."""
        return write_text_atomic(path, self.to_yaml())

    @classmethod
    def load(cls, path: str | os.PathLike) -> LinearModel:
        """Read a model file."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise IdentificationError(f'{path}: cannot read ({exc.strerror})') from None
        return cls.from_yaml(text, str(path))
