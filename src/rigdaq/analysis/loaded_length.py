"""Loaded length: scale EPLS stiffnesses from one hanger layout to another (Eq 3.5 - 3.8).

Kat (2012) Ch 3 section 4 treats the spring as a simply supported beam loaded at the axle seat,
a from the front hanger and b from the rear one, loaded length L = a + b (Decision, digest
section 4: always a + b; the printed Pos3 L = 908 mm is a typo for 948 mm).
"""

import dataclasses
from typing import Any, TypeVar, cast

from rigdaq.errors import ConfigError, GeometryError

__all__ = ["TABLE_2_1", "layout", "predict_layout", "scale_stiffness"]

TABLE_2_1: dict[str, tuple[float, float]] = {
    "Min": (0.430, 0.398),
    "Pos1": (0.450, 0.418),
    "Pos2": (0.470, 0.438),
    "Pos3": (0.490, 0.458),
    "Normal": (0.510, 0.478),
    "Pos4": (0.530, 0.498),
    "Pos5": (0.530, 0.518),
}
"""Kat (2012) Table 2.1: hanger centre spacing (front a, rear b) from the axle centre [m].

Pos4 and Pos5 both list front 0.530 m in the thesis; kept as printed.
"""

Layout = str | tuple[float, float]
P = TypeVar("P")


def layout(where: Layout) -> tuple[float, float]:
    """Front and rear distances (a, b) [m] of a Table 2.1 position name or an (a, b) pair."""
    if isinstance(where, str):
        if where not in TABLE_2_1:
            raise ConfigError("TABLE_2_1", "layout", where, f"one of {', '.join(TABLE_2_1)}")
        return TABLE_2_1[where]
    a, b = (float(v) for v in where)
    if not (a > 0.0 and b > 0.0):
        raise GeometryError(f"hanger distances must be positive, got a={a!r}, b={b!r}")
    return a, b


def _beam_factor(a: float, b: float) -> float:
    """a b (b^2 + a^2 - L^2) / L, the layout-dependent denominator of Eq 3.6."""
    if not (a > 0.0 and b > 0.0):
        raise GeometryError(f"hanger distances must be positive, got a={a!r}, b={b!r}")
    length = a + b
    return a * b * (b * b + a * a - length * length) / length


def scale_stiffness(k1: float, a1: float, b1: float, a2: float, b2: float) -> float:
    """Stiffness in layout 2 from the stiffness in layout 1, Kat (2012) Eq 3.8.

    Parameters
    ----------
    k1 : float
        Stiffness measured in layout 1 [N/m] (any sign; the ratio is positive).
    a1, b1, a2, b2 : float
        Distances from the load point to the two supports in each layout [m], L = a + b.

    Returns
    -------
    float
        k2 [N/m].

    Notes
    -----
    Eq 3.6, k = 6 L E I / (a b (b^2 + a^2 - L^2)), for the same beam in two layouts gives

    .. math:: k_2 = k_1 \\frac{b_1 a_1 L_2 (b_1^2 + a_1^2 - L_1^2)}
                             {b_2 a_2 L_1 (b_2^2 + a_2^2 - L_2^2)}

    Examples
    --------
    >>> round(scale_stiffness(1.0, 0.5, 0.5, 0.25, 0.25), 6)
    8.0
    """
    return k1 * _beam_factor(a1, b1) / _beam_factor(a2, b2)


def predict_layout(params: P, from_layout: Layout, to_layout: Layout) -> P:
    """Scale k, kL and kUL of a fit or model from one hanger layout to another (Eq 3.8).

    Parameters
    ----------
    params : dataclass or dict
        An EPLS model (:mod:`rigdaq.analysis.epls`), a ``FitResult`` or a dict holding k, kL
        and kUL [N/m]; other entries (fy, n) do not depend on the loaded length.
    from_layout, to_layout : str or (a, b)
        Table 2.1 position names ("Normal", "Pos3", ...) or (front, rear) distances [m].

    Returns
    -------
    Same type as ``params`` with the three stiffnesses scaled.

    Examples
    --------
    >>> predict_layout({"k": 4e6, "kL": 1.5e6, "kUL": 1.2e6}, "Normal", "Normal")["kL"]
    1500000.0
    """
    a1, b1 = layout(from_layout)
    a2, b2 = layout(to_layout)

    def scaled(values: dict[str, float]) -> dict[str, float]:
        out = dict(values)
        for key in ("k", "kL", "kUL"):
            out[key] = scale_stiffness(values[key], a1, b1, a2, b2)
        return out

    obj: Any = params
    if isinstance(obj, dict):
        return cast(P, scaled(obj))
    fitted = getattr(obj, "params", None)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type) and isinstance(fitted, dict):
        return cast(P, dataclasses.replace(obj, params=scaled(fitted)))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        current = {key: getattr(obj, key) for key in ("k", "kL", "kUL")}
        return cast(P, dataclasses.replace(obj, **scaled(current)))
    raise ConfigError("predict_layout", "params", type(params).__name__, "a model, fit or dict")
