"""Fit metrics: free-run NRMSE fit %, RMSE, max abs error, VAF."""

from __future__ import annotations

import numpy as np

__all__ = ['fit_metrics', 'nrmse_fit_percent']


def nrmse_fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """100 (1 - ||y - y_hat|| / ||y - mean(y)||), over all outputs together."""
    y, y_hat = np.atleast_2d(y), np.atleast_2d(y_hat)
    spread = np.linalg.norm(y - y.mean(axis=-1, keepdims=True))
    if spread == 0:
        return float('nan')
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread))


def fit_metrics(y: np.ndarray, y_hat: np.ndarray) -> dict[str, float]:
    """fit_percent, rmse, max_abs_error, vaf_percent of a prediction y_hat of y."""
    y, y_hat = np.atleast_2d(y), np.atleast_2d(y_hat)
    error = y - y_hat
    variance = float(np.var(y))
    return {
        'samples': int(y.shape[-1]),
        'fit_percent': nrmse_fit_percent(y, y_hat),
        'rmse': float(np.sqrt(np.mean(error**2))),
        'max_abs_error': float(np.max(np.abs(error))),
        'vaf_percent': (float(100.0 * (1.0 - np.var(error) / variance)) if variance
                        else float('nan')),
    }
