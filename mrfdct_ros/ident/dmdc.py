"""Dynamic mode decomposition with control (Proctor, Brunton, Kutz 2016), two solvers.

Both fit X' = A X + B U, i.e. G = [A B] = X' pinv([X; U]) (the paper's eqs. 13-18):

* exact_dmdc: truncated SVDs of Omega = [X; U] (rank p) and of X' (rank r), reduced operators
  A~, B~, eigenvalues and DMD modes.
* GramAccumulator: sums Omega Omega^T, X' Omega^T and X' X'^T chunk by chunk (O(N) time,
  constant memory) and solves the same problem from them; Omega = U S V^T gives
  Omega Omega^T = U S^2 U^T, so the rank-p solution is available from the Gram matrix too.

Rows of Omega and X are divided by their RMS before any truncation and the scaling is undone
in the returned A and B: the rows differ by orders of magnitude (torque ~30, current ~1, its
second derivative ~1e4) and an unscaled truncation would drop the current itself.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from mrfdct_ros.ident.errors import IdentificationError

__all__ = ['DmdcResult', 'GramAccumulator', 'IllConditionedWarning', 'choose_rank', 'exact_dmdc']

CONDITION_WARN = 1e6  # on cond(scaled Omega)
# The Gram matrix squares the condition number: below this relative size its singular values
# are rounding noise, so the streaming path treats them as zero.
GRAM_RELATIVE_TOLERANCE = 1e-7


class IllConditionedWarning(UserWarning):
    """The regression matrix is close to singular; the fitted model may be unreliable."""


@dataclass
class DmdcResult:
    """A fitted DMDc operator in physical units, with its reduced quantities."""

    a: np.ndarray            # n x n
    b: np.ndarray            # n x q
    eigenvalues: np.ndarray  # of A~ (equal to the non-zero eigenvalues of A)
    modes: np.ndarray        # DMD modes Phi (n x r), in scaled state coordinates
    rank_omega: int          # p
    rank_output: int         # r
    singular_values: np.ndarray  # of the scaled Omega
    condition_number: float      # of the scaled Omega (full rank)


def choose_rank(singular_values: np.ndarray, rank: int | None, energy: float | None,
                limit: int, what: str, relative_tolerance: float | None = None) -> int:
    """Rank from an explicit value or a cumulative energy threshold (None, None: full)."""
    relative = relative_tolerance or max(limit, 1) * np.finfo(float).eps
    tolerance = singular_values[0] * relative
    usable = int(np.sum(singular_values > tolerance))
    if rank is not None:
        if not 1 <= rank <= limit:
            raise IdentificationError(f'{what} rank {rank} is outside 1..{limit}')
        if rank > usable:
            raise IdentificationError(
                f'{what} rank {rank} exceeds the numerical rank {usable} of the data')
        return rank
    if energy is not None:
        if not 0.0 < energy <= 1.0:
            raise IdentificationError(f'{what} energy threshold {energy} is outside (0, 1]')
        cumulative = np.cumsum(singular_values**2) / np.sum(singular_values**2)
        return min(int(np.searchsorted(cumulative, energy - 1e-15) + 1), usable)
    if usable < limit:
        raise IdentificationError(
            f'{what} is rank deficient ({usable} of {limit}): an input or state never varies '
            'independently; remove it or set a rank')
    return limit


def _row_scales(sum_squares: np.ndarray, count: int) -> np.ndarray:
    scales = np.sqrt(sum_squares / count)
    scales[scales == 0] = 1.0
    return scales


def _solve_from_factors(xp_omega_t, u_omega, s_omega, n, rank_p, u_out, rank_r):
    """G_s = X'_s V S^-1 U^T written with X'_s Omega_s^T = (X'_s V S) U^T."""
    up = u_omega[:, :rank_p]
    sp = s_omega[:rank_p]
    # X'_s V_p S_p^-1 = X'_s Omega_s^T U_p S_p^-2
    core = xp_omega_t @ up / sp**2
    ur = u_out[:, :rank_r]
    a_tilde = ur.T @ core @ up[:n].T @ ur
    b_tilde = ur.T @ core @ up[n:].T
    eigenvalues, w = np.linalg.eig(a_tilde)
    modes = core @ up[:n].T @ ur @ w
    return ur @ a_tilde @ ur.T, ur @ b_tilde, eigenvalues, modes


def _eig_if_square(a_s):
    if a_s.shape[0] != a_s.shape[1]:
        return np.empty(0, complex), np.empty((a_s.shape[0], 0), complex)
    return np.linalg.eig(a_s)


def _finish(a_s, b_s, sx, su, eigenvalues, modes, p, r, s_omega):
    cond = float(s_omega[0] / s_omega[-1]) if s_omega[-1] > 0 else np.inf
    n_out = a_s.shape[0]
    a = a_s * sx[:n_out, None] / sx[None, :]
    b = b_s * sx[:n_out, None] / su[None, :]
    return DmdcResult(a, b, eigenvalues, modes, p, r, s_omega, cond)


def _wide_svd(matrix: np.ndarray):
    """Economy SVD of a few-rows, many-columns matrix.

    LAPACK is ~2.5x faster on the transposed (tall, Fortran-ordered) view of a C-ordered
    wide matrix; M^T = V S U^T gives the same factors.
    """
    v, s, ut = np.linalg.svd(matrix.T, full_matrices=False)
    return ut.T, s, v.T


def exact_dmdc(x: np.ndarray, xp: np.ndarray, u: np.ndarray, rank_omega: int | None = None,
               rank_output: int | None = None, energy_omega: float | None = None,
               energy_output: float | None = None, scale: bool = True) -> DmdcResult:
    """Exact DMDc through truncated SVDs of the row-scaled Omega = [X; U] and X'.

    x: n x m states, u: q x m inputs (columns are time); xp: the next states, or only the
    first n_out <= n state rows of them (delay embeddings fit just the newest block; the
    returned a is then n_out x n and eigenvalues/modes are left empty).
    Full ranks (default) give the least-squares G = X' pinv(Omega).
    """
    x, xp, u = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (x, xp, u))
    n, m = x.shape
    q = u.shape[0]
    n_out = xp.shape[0]
    if xp.shape[1] != m or n_out > n or u.shape[1] != m:
        raise IdentificationError(f"shape mismatch: X {x.shape}, X' {xp.shape}, U {u.shape}")
    omega = np.vstack([x, u])
    so = _row_scales(np.einsum('ij,ij->i', omega, omega), m) if scale else np.ones(n + q)
    sx = so[:n]
    omega_s = omega / so[:, None]
    xp_s = xp / sx[:n_out, None]
    u_omega, s_omega, vt = _wide_svd(omega_s)
    p = choose_rank(s_omega, rank_omega, energy_omega, min(n + q, m), 'Omega')
    truncated = p < n + q or bool(rank_output or energy_output)
    if truncated and n_out != n:
        raise IdentificationError("rank truncation needs X' with all state rows (no delays)")
    if rank_output or energy_output:
        u_out, s_out, _ = _wide_svd(xp_s)
        r = choose_rank(s_out, rank_output, energy_output, min(n, m), "X'")
    else:
        u_out, r = np.eye(n), n
    if r > p:
        raise IdentificationError(f"X' rank {r} exceeds the Omega rank {p}")
    if not truncated or (p == n + q and r == n):
        # Full ranks: G = X'_s V S^-1 U^T directly (no projection onto X' basis needed).
        g_s = (xp_s @ vt.T / s_omega) @ u_omega.T
        a_s, b_s = g_s[:, :n], g_s[:, n:]
        eigenvalues, modes = _eig_if_square(a_s)
    else:
        xp_omega_t = xp_s @ omega_s.T
        a_s, b_s, eigenvalues, modes = _solve_from_factors(
            xp_omega_t, u_omega, s_omega, n, p, u_out, r)
    result = _finish(a_s, b_s, sx, so[n:], eigenvalues, modes, p, r, s_omega)
    _warn_conditioning(result.condition_number)
    return result


def _warn_conditioning(cond: float) -> None:
    if not np.isfinite(cond) or cond > CONDITION_WARN:
        warnings.warn(
            f'regression matrix is ill-conditioned (condition number {cond:.3g} of the scaled '
            f'[X; U]); the model may not be trustworthy', IllConditionedWarning, stacklevel=3)


class GramAccumulator:
    """Streaming DMDc: accumulate Gram matrices over chunks, then solve once.

    Memory is O((n + q)^2) whatever the number of samples; add() costs O(chunk (n + q)^2).
    """

    def __init__(self, n_states: int, n_inputs: int, n_outputs: int | None = None):
        """Start empty for n_states states, n_inputs inputs and n_outputs X' rows."""
        self.n = n_states
        self.q = n_inputs
        self.n_out = n_states if n_outputs is None else n_outputs
        size = n_states + n_inputs
        self.omega_omega_t = np.zeros((size, size))
        self.xp_omega_t = np.zeros((self.n_out, size))
        self.xp_xp_t = np.zeros((self.n_out, self.n_out))
        self.count = 0

    def add(self, x: np.ndarray, xp: np.ndarray, u: np.ndarray) -> None:
        """Add the snapshot pairs of one chunk (columns are time, as in exact_dmdc)."""
        x, xp, u = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (x, xp, u))
        if x.shape[0] != self.n or xp.shape != (self.n_out, x.shape[1]) or \
                u.shape != (self.q, x.shape[1]):
            raise IdentificationError(
                f"chunk shapes X {x.shape}, X' {xp.shape}, U {u.shape} do not match "
                f'{self.n} states and {self.q} inputs')
        omega = np.vstack([x, u])
        self.omega_omega_t += omega @ omega.T
        self.xp_omega_t += xp @ omega.T
        self.xp_xp_t += xp @ xp.T
        self.count += x.shape[1]

    def merge(self, other: GramAccumulator) -> None:
        """Add another accumulator's sums (e.g. from another segment or worker)."""
        self.omega_omega_t += other.omega_omega_t
        self.xp_omega_t += other.xp_omega_t
        self.xp_xp_t += other.xp_xp_t
        self.count += other.count

    def solve(self, rank_omega: int | None = None, rank_output: int | None = None,
              energy_omega: float | None = None, energy_output: float | None = None,
              scale: bool = True) -> DmdcResult:
        """Solve for A, B from the accumulated sums (same options as exact_dmdc)."""
        n, q = self.n, self.q
        if self.count < n + q:
            raise IdentificationError(
                f'{self.count} snapshot pairs are fewer than the {n + q} regressors')
        so = _row_scales(np.diag(self.omega_omega_t).copy(), self.count) if scale \
            else np.ones(n + q)
        sx = so[:self.n_out]
        gram = self.omega_omega_t / np.outer(so, so)
        xp_omega_t = self.xp_omega_t / np.outer(sx, so)
        xp_xp_t = self.xp_xp_t / np.outer(sx, sx)
        # Eigen-decomposition of the symmetric Gram matrix = SVD of Omega squared.
        evals, evecs = np.linalg.eigh(gram)
        order = np.argsort(evals)[::-1]
        s_omega = np.sqrt(np.clip(evals[order], 0.0, None))
        u_omega = evecs[:, order]
        p = choose_rank(s_omega, rank_omega, energy_omega, n + q, 'Omega',
                        GRAM_RELATIVE_TOLERANCE)
        truncated = p < n + q or bool(rank_output or energy_output)
        if truncated and self.n_out != n:
            raise IdentificationError("rank truncation needs X' with all state rows (no delays)")
        if rank_output or energy_output:
            out_evals, out_vecs = np.linalg.eigh(xp_xp_t)
            out_order = np.argsort(out_evals)[::-1]
            s_out = np.sqrt(np.clip(out_evals[out_order], 0.0, None))
            u_out = out_vecs[:, out_order]
            r = choose_rank(s_out, rank_output, energy_output, n, "X'", GRAM_RELATIVE_TOLERANCE)
        else:
            u_out, r = np.eye(n), n
        if r > p:
            raise IdentificationError(f"X' rank {r} exceeds the Omega rank {p}")
        if not truncated or (p == n + q and r == n):
            # Full rank: a Cholesky solve of the scaled normal equations is the careful path.
            try:
                chol = np.linalg.cholesky(gram)
                g_s = np.linalg.solve(chol.T, np.linalg.solve(chol, xp_omega_t.T)).T
            except np.linalg.LinAlgError:
                g_s = xp_omega_t @ (u_omega / s_omega**2) @ u_omega.T
            a_s, b_s = g_s[:, :n], g_s[:, n:]
            eigenvalues, modes = _eig_if_square(a_s)
        else:
            a_s, b_s, eigenvalues, modes = _solve_from_factors(
                xp_omega_t, u_omega, s_omega, n, p, u_out, r)
        result = _finish(a_s, b_s, so[:n], so[n:], eigenvalues, modes, p, r, s_omega)
        _warn_conditioning(result.condition_number)
        return result
