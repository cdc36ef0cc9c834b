"""Forces at the front and rear hangers from the spring force, Kat (2012) ch. 4, Eq 4.1-4.6.

Model 1 gives the vertical hanger forces from the force and moment balance about the axle seat;
Model 2 adds the longitudinal forces of a line contact on the sloped spring. Compression is
negative, as everywhere in rigdaq: a compressive (negative) spring force gives positive FzF, FzR.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rigdaq.errors import GeometryError, SignalError

FloatArray = npt.NDArray[np.float64]

#: Eq 4.3: alpha_f = 337.5 z + 19.3 [deg], z [m] (fit of Table 4.1).
FRONT_SLOPE_FIT = (337.5, 19.3)
#: Eq 4.4: alpha_r = 298 z + 18.4 [deg], z [m] (fit of Table 4.2).
REAR_SLOPE_FIT = (298.0, 18.4)


@dataclass(frozen=True)
class HangerForces:
    """Front and rear hanger forces [N]; FxF and FxR are None for Model 1 (no deflection)."""

    FzF: FloatArray
    FzR: FloatArray
    FxF: FloatArray | None = None
    FxR: FloatArray | None = None

    @property
    def model(self) -> int:
        """1 for the vertical-only model, 2 with the longitudinal forces."""
        return 1 if self.FxF is None else 2


def front_slope(z: npt.ArrayLike) -> FloatArray:
    """Spring slope at the front hanger contact [deg] for deflection z [m], Kat (2012) Eq 4.3."""
    gain, offset = FRONT_SLOPE_FIT
    return gain * np.asarray(z, dtype=np.float64) + offset


def rear_slope(z: npt.ArrayLike) -> FloatArray:
    """Spring slope at the rear hanger contact [deg] for deflection z [m], Kat (2012) Eq 4.4."""
    gain, offset = REAR_SLOPE_FIT
    return gain * np.asarray(z, dtype=np.float64) + offset


def fit_slope(z: npt.ArrayLike, slope_deg: npt.ArrayLike) -> tuple[float, float]:
    """Least-squares line alpha = gain z + offset through measured slopes (Tables 4.1, 4.2).

    Returns
    -------
    (gain, offset) : tuple of float
        In deg/m and deg; the Table 4.1 points give about (337.5, 19.3).
    """
    zs = np.asarray(z, dtype=np.float64)
    alpha = np.asarray(slope_deg, dtype=np.float64)
    if zs.shape != alpha.shape or zs.size < 2 or np.ptp(zs) == 0.0:
        raise SignalError("a slope fit needs at least two distinct deflections, one slope each")
    gain, offset = np.polyfit(zs, alpha, 1)
    return float(gain), float(offset)


def hanger_forces(
    spring_force: npt.ArrayLike,
    lf: float,
    lr: float,
    z: npt.ArrayLike | None = None,
) -> HangerForces:
    """Hanger forces of Model 1 (vertical) or, with a deflection, Model 2, Kat (2012) ch. 4.

    Parameters
    ----------
    spring_force : array_like
        Spring force Fs at the axle seat [N], compression negative.
    lf, lr : float
        Distances from the axle seat to the front and rear hangers [m] (Table 2.1).
    z : array_like, optional
        Spring deflection [m] (compression negative), broadcastable with ``spring_force``.
        Given, Model 2 adds the longitudinal forces.

    Returns
    -------
    HangerForces
        ``FzF``, ``FzR`` and, for Model 2, ``FxF``, ``FxR``.

    Notes
    -----
    Eq 4.1, 4.2: FzF = -lr Fs / (lr + lf), FzR = -lf Fs / (lr + lf); each hanger takes the
    other span over the total, so the nearer hanger takes more, and FzF + FzR = -Fs.
    Model 2, line contact, theta = 90 deg - alpha and tan(theta) = Fz / Fx with the slopes of
    Eq 4.3, 4.4, gives Eq 4.5 FxF = FzF / tan(70.7 deg - 337.5 z) and
    Eq 4.6 FxR = -FzR / tan(71.6 deg - 298 z) (the angle terms in degrees).

    Examples
    --------
    >>> r = hanger_forces(-1000.0, lf=0.51, lr=0.478)
    >>> round(float(r.FzF), 3), round(float(r.FzR), 3)
    (483.806, 516.194)
    """
    if not (lf > 0.0 and lr > 0.0):
        raise GeometryError(f"hanger distances must be > 0, got lf={lf!r}, lr={lr!r}")
    fs = np.asarray(spring_force, dtype=np.float64)
    span = lf + lr
    fzf = -lr * fs / span
    fzr = -lf * fs / span
    if z is None:
        return HangerForces(fzf, fzr)
    deflection = np.asarray(z, dtype=np.float64)
    theta_f = np.deg2rad(90.0 - front_slope(deflection))
    theta_r = np.deg2rad(90.0 - rear_slope(deflection))
    fzf, fzr = np.broadcast_arrays(fzf, fzr, theta_f)[:2]
    return HangerForces(fzf, fzr, fzf / np.tan(theta_f), -fzr / np.tan(theta_r))


def six_component_loads(fx: npt.ArrayLike, fz: npt.ArrayLike, point: npt.ArrayLike) -> FloatArray:
    """Equivalent loads at a 6clc centre of a hanger force, Kat (2012) Eq A.4.

    Parameters
    ----------
    fx, fz : array_like
        Longitudinal and vertical hanger force [N] (no lateral force in Models 1 and 2).
    point : array_like, shape (3,)
        Contact point (dx, dy, dz) relative to the 6clc centre of volume [m].

    Returns
    -------
    numpy.ndarray, shape (..., 6)
        Fx, Fy, Fz, Mx, My, Mz, to compare with all six measured components.

    Notes
    -----
    With FAy = 0: Mx = dy Fz, My = dz Fx - dx Fz, Mz = -dy Fx.
    """
    dx, dy, dz = (float(v) for v in np.asarray(point, dtype=np.float64).reshape(3))
    fx_a, fz_a = np.broadcast_arrays(np.asarray(fx, np.float64), np.asarray(fz, np.float64))
    zero = np.zeros_like(fx_a)
    return np.stack([fx_a, zero, fz_a, dy * fz_a, dz * fx_a - dx * fz_a, -dy * fx_a], axis=-1)


#: Columns of :func:`measured_hangers`.
HANGER_COLUMNS = ("FxF", "FzF", "FxR", "FzR")


def measured_hangers(front: npt.ArrayLike, rear: npt.ArrayLike) -> FloatArray:
    """Hanger forces FxF, FzF, FxR, FzR [N] measured by the front and rear 6clcs.

    Each hanger's force is the 6clc's equivalent Fx and Fz (Eq A.5 loads, (..., 6) Fx, Fy,
    Fz, Mx, My, Mz); returns (..., 4) in the order of :data:`HANGER_COLUMNS`.
    """
    f, r = np.asarray(front, np.float64), np.asarray(rear, np.float64)
    return np.stack([f[..., 0], f[..., 2], r[..., 0], r[..., 2]], axis=-1)


def loadcell_spring_force(front: npt.ArrayLike, rear: npt.ArrayLike) -> FloatArray:
    """The spring force [N] the load cells measure: Fs = -(FzF + FzR), Eq 4.1 + 4.2 summed.

    ``front``, ``rear`` are the 6clcs' Eq A.5 loads (..., 6); compression negative, so the
    hangers' positive FzF, FzR of a compressed spring give a negative Fs. (The actuator's own
    load cell measures the same force as ``actuator_force``.)

    Examples
    --------
    >>> r = hanger_forces(-1000.0, lf=0.51, lr=0.478)
    >>> loads = lambda fz: [0.0, 0.0, fz, 0.0, 0.0, 0.0]
    >>> round(float(loadcell_spring_force(loads(r.FzF), loads(r.FzR))), 9)
    -1000.0
    """
    f, r = np.asarray(front, np.float64), np.asarray(rear, np.float64)
    out: FloatArray = -(f[..., 2] + r[..., 2])
    return out
