"""Fit metrics: free-run NRMSE fit %, RMSE, max abs error, VAF, over data in blocks."""

from __future__ import annotations

import numpy as np

__all__ = ['FitAccumulator', 'RunningMoments', 'fit_metrics', 'nrmse_fit_percent']


class RunningMoments:
    """Count, mean and sum of squared deviations per row, merged block by block (Chan et al.).

    Gives np.mean / np.var of the concatenated blocks without keeping them.
    """

    def __init__(self, rows: int = 1):
        """Start empty for rows rows."""
        self.count = 0
        self.mean = np.zeros(rows)
        self.m2 = np.zeros(rows)

    def add(self, block: np.ndarray) -> None:
        """Add columns (rows x m, or a 1-D array for one row)."""
        block = np.atleast_2d(block)
        m = block.shape[-1]
        if not m:
            return
        mean = block.mean(axis=-1)
        m2 = np.sum((block - mean[:, None])**2, axis=-1)
        total = self.count + m
        delta = mean - self.mean
        self.mean = self.mean + delta * (m / total)
        self.m2 = self.m2 + m2 + delta**2 * (self.count * m / total)
        self.count = total

    @property
    def variance(self) -> np.ndarray:
        """Population variance per row."""
        return self.m2 / self.count if self.count else np.full_like(self.m2, np.nan)

    @property
    def pooled_variance(self) -> float:
        """Variance of all rows' values together (np.var of the whole array)."""
        if not self.count:
            return float('nan')
        spread = np.sum((self.mean - self.mean.mean())**2)
        return float((np.sum(self.m2) + self.count * spread) / (self.count * len(self.mean)))


class FitAccumulator:
    """fit_metrics of a prediction given block by block: the same numbers, constant memory."""

    def __init__(self):
        """Start empty; the number of outputs is taken from the first block."""
        self.measured: RunningMoments | None = None
        self.error: RunningMoments | None = None
        self.output_sum_squares: np.ndarray | None = None  # of the error, per output
        self.max_abs_error = 0.0

    def add(self, y: np.ndarray, y_hat: np.ndarray) -> None:
        """Add measured y and predicted y_hat (outputs x samples)."""
        y, y_hat = np.atleast_2d(y), np.atleast_2d(y_hat)
        if self.measured is None:
            self.measured, self.error = RunningMoments(y.shape[0]), RunningMoments(y.shape[0])
        error = y - y_hat
        self.measured.add(y)
        self.error.add(error)
        rows = np.sum(error**2, axis=1)
        self.output_sum_squares = rows if self.output_sum_squares is None else \
            self.output_sum_squares + rows
        if error.size:
            self.max_abs_error = max(self.max_abs_error, float(np.max(np.abs(error))))

    @property
    def sum_squares(self) -> float:
        """Squared error summed over every output and sample."""
        return float(np.sum(self.output_sum_squares)) if self.output_sum_squares is not None \
            else 0.0

    @property
    def fit_percent(self) -> float:
        """100 (1 - ||y - y_hat|| / ||y - mean(y)||), over all outputs together."""
        spread = float(np.sum(self.measured.m2)) if self.measured else 0.0
        if spread == 0:
            return float('nan')
        return float(100.0 * (1.0 - np.sqrt(self.sum_squares / spread)))

    @property
    def output_fit_percent(self) -> list[float]:
        """fit_percent of each output (row) on its own."""
        if self.measured is None:
            return []
        with np.errstate(divide='ignore', invalid='ignore'):
            fits = 100.0 * (1.0 - np.sqrt(self.output_sum_squares / self.measured.m2))
        return [float(f) if np.isfinite(f) else float('nan') for f in fits]

    def result(self) -> dict[str, float]:
        """samples, fit_percent, rmse, max_abs_error, vaf_percent, output_fit_percent."""
        count = self.measured.count if self.measured else 0
        values = count * (len(self.measured.mean) if self.measured else 0)
        variance = self.measured.pooled_variance if count else 0.0
        return {
            'samples': int(count),
            'fit_percent': self.fit_percent,
            'rmse': float(np.sqrt(self.sum_squares / values)) if values else float('nan'),
            'max_abs_error': self.max_abs_error,
            'vaf_percent': (float(100.0 * (1.0 - self.error.pooled_variance / variance))
                            if variance else float('nan')),
            'output_fit_percent': self.output_fit_percent,
        }


def nrmse_fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """100 (1 - ||y - y_hat|| / ||y - mean(y)||), over all outputs together."""
    accumulator = FitAccumulator()
    accumulator.add(y, y_hat)
    return accumulator.fit_percent


def fit_metrics(y: np.ndarray, y_hat: np.ndarray) -> dict[str, float]:
    """fit_percent, rmse, max_abs_error, vaf_percent of a prediction y_hat of y."""
    accumulator = FitAccumulator()
    accumulator.add(y, y_hat)
    return accumulator.result()
