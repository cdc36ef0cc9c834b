"""A 6clc calibrated as a unit: the 6x6 matrix from cell forces to loads by least squares.

Force/torque sensor makers calibrate the whole sensor against known applied loads instead of
trusting its geometry. Kat (2012) blamed the disagreements of his 6clcs on uncertain application
points (App. A.2.3); comparing the fitted matrix with the geometric one of Eq A.5 settles such a
question.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.errors import CalibrationError
from rigdaq.loadcell.sixaxis import LOAD_ORDER


@dataclass(frozen=True)
class MatrixFit:
    """``matrix`` (6x6, loads = cells @ matrix.T), its per-element standard error, residual rms."""

    matrix: NDArray[np.float64]
    std_error: NDArray[np.float64]
    covariance: NDArray[np.float64]  # (6, 6, 6): covariance of each output row's coefficients
    residual_rms: NDArray[np.float64]  # per load channel, on the fitting data

    def loads(self, cell_forces: ArrayLike) -> NDArray[np.float64]:
        """Loads (..., 6) from cell forces (..., 6) with the fitted matrix."""
        out: NDArray[np.float64] = np.asarray(cell_forces, dtype=float) @ self.matrix.T
        return out


def fit_matrix(cell_forces: ArrayLike, loads: ArrayLike) -> MatrixFit:
    """Least-squares 6x6 matrix M with loads ~ M @ cells, row by row, with covariance.

    Row i solves min ||C m_i - L_i||; its covariance is s_i^2 (C^T C)^-1 with s_i^2 the residual
    variance (N - 6 degrees of freedom). The applied loads must excite all six directions:
    a rank-deficient design is refused.
    """
    c = np.asarray(cell_forces, dtype=float)
    y = np.asarray(loads, dtype=float)
    if c.ndim != 2 or c.shape[1] != 6 or y.shape != c.shape:
        raise CalibrationError(f"need (N, 6) cell forces and loads, got {c.shape} and {y.shape}")
    n = c.shape[0]
    if n <= 6 or np.linalg.matrix_rank(c) < 6:
        raise CalibrationError(
            "the applied load cases do not excite all six cells independently "
            f"(rank {np.linalg.matrix_rank(c)} of 6 with {n} samples): add load cases"
        )
    m, *_ = np.linalg.lstsq(c, y, rcond=None)
    res = y - c @ m
    s2 = (res**2).sum(axis=0) / (n - 6)
    inv = np.linalg.inv(c.T @ c)
    cov = s2[:, None, None] * inv[None, :, :]
    std = np.sqrt(np.stack([np.diag(cv) for cv in cov]))
    return MatrixFit(m.T, std, cov, np.sqrt((res**2).mean(axis=0)))


def crosstalk(
    measured_with: ArrayLike, true_matrix: ArrayLike, full_scale: ArrayLike
) -> NDArray[np.float64]:
    """Crosstalk [% of full scale] when loads are computed with ``measured_with`` but the sensor
    truly follows ``true_matrix``.

    K = M_used M_true^-1 - I maps true loads to load errors; entry (j, i) scaled by
    FS_i / FS_j x 100 is the error on channel j, in percent of its full scale, for a full-scale
    load on channel i alone. ``full_scale`` has one value per channel (N or N.m).
    """
    k = np.asarray(measured_with, float) @ np.linalg.inv(np.asarray(true_matrix, float)) - np.eye(6)
    fs = np.asarray(full_scale, dtype=float)
    if fs.shape != (6,) or np.any(fs <= 0):
        raise CalibrationError(f"full_scale needs six positive values ({', '.join(LOAD_ORDER)})")
    out: NDArray[np.float64] = k * fs[None, :] / fs[:, None] * 100
    return out
