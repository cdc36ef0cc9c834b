"""Theoretical leaf-spring stiffness of Kat (2012) Appendix B: cantilevers, SAE, simple beams.

Stiffnesses here are positive magnitudes (force per deflection along the load). The thesis's
compression-negative convention applies to forces and displacements, not to these rates: a
caller comparing with a fitted EPLS stiffness compares magnitudes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence

from rigdaq.errors import GeometryError

REGIMES = ("solid", "layered")
#: Reach of a full-length blade in :func:`stack_sections`: past any load point.
FULL_LENGTH = math.inf

#: SAE Spring Design Manual (1996) stiffening factors for Eq B.3.
SAE_FACTOR_THREE_FULL_LENGTH = 1.25
SAE_FACTOR_ALL_FULL_LENGTH = 1.5


def _positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0.0:
            raise GeometryError(f"{name} must be > 0, got {value!r}")


def solid_second_moment(width: float, thickness: float, blades: int) -> float:
    """Second moment of a stack of blades that cannot slip (solid beam), Kat (2012) App. B.

    Notes
    -----
    I = b (h n)^3 / 12 for n blades of width b and thickness h.

    Examples
    --------
    >>> round(solid_second_moment(0.076, 0.014, 3) / layered_second_moment(0.076, 0.014, 3), 9)
    9.0
    """
    _positive(width=width, thickness=thickness, blades=blades)
    return width * (thickness * blades) ** 3 / 12.0


def layered_second_moment(width: float, thickness: float, blades: int) -> float:
    """Second moment of a stack of blades that slip freely (layered beam), Kat (2012) App. B.

    Notes
    -----
    I = n b h^3 / 12: each blade bends about its own neutral axis.
    """
    _positive(width=width, thickness=thickness, blades=blades)
    return blades * width * thickness**3 / 12.0


def cantilever_stiffness(E: float, sections: Iterable[tuple[float, float]]) -> float:
    """Tip stiffness of a non-prismatic cantilever by superposition, Kat (2012) Eq B.1, B.2.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    sections : iterable of (length, second_moment)
        Prismatic sections [m, m^4] from the clamped root to the loaded tip.

    Returns
    -------
    float
        Load per tip deflection [N/m].

    Notes
    -----
    Table B.1: each section j flexes alone with the others rigid. With P at the tip and d_j the
    distance from the section's outer end to the tip (moment M_j = P d_j there), its own end
    deflection and rotation are

    .. math::

        \\delta_j = \\frac{P l_j^3}{3 E I_j} + \\frac{M_j l_j^2}{2 E I_j}, \\quad
        \\theta_j = \\frac{P l_j^2}{2 E I_j} + \\frac{M_j l_j}{E I_j},

    and the rotation is carried out to the tip: v = sum_j (delta_j + theta_j d_j), k = P / v.
    A prismatic beam gives k = 3 E I / l^3.
    """
    _positive(E=E)
    pieces = [(float(length), float(inertia)) for length, inertia in sections]
    if not pieces:
        raise GeometryError("a cantilever needs at least one section")
    for length, inertia in pieces:
        _positive(section_length=length, second_moment=inertia)
    compliance = 0.0
    outboard = sum(length for length, _ in pieces)
    for length, inertia in pieces:
        outboard -= length
        moment = outboard  # per unit tip load
        own = length**3 / (3 * E * inertia) + moment * length**2 / (2 * E * inertia)
        rotation = length**2 / (2 * E * inertia) + moment * length / (E * inertia)
        compliance += own + rotation * outboard
    return 1.0 / compliance


def sae_layered_stiffness(E: float, I_total: float, l: float, stiffening_factor: float) -> float:
    """Layered cantilever stiffness of the SAE Spring Design Manual, Kat (2012) Eq B.3.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    I_total : float
        Sum of the blades' own second moments at the clamp, n b h^3 / 12 [m^4].
    l : float
        Cantilever length, clamp to load point [m].
    stiffening_factor : float
        1.25 for truck springs with untapered ends and three full-length blades, 1.5 when all
        blades are full length (``SAE_FACTOR_*``).

    Notes
    -----
    k = 2 E sum(I) / l^3 * SF. The factor 2 is the ideal graduated (triangular) stack; SF = 1.5
    turns it into the prismatic 3 E I / l^3.
    """
    _positive(E=E, I_total=I_total, l=l, stiffening_factor=stiffening_factor)
    return 2.0 * E * I_total / l**3 * stiffening_factor


def combine_parallel(ka: float, kb: float) -> float:
    """Front and rear cantilevers in parallel, Kat (2012) Eq B.4: keq = ka + kb.

    Right only when ka and kb include the initial rotation of the common section; see
    :func:`simply_supported_cantilevers`.
    """
    return ka + kb


def combine_sae(ka: float, kb: float, a: float, b: float) -> float:
    """SAE combination of front and rear cantilevers, Kat (2012) Eq B.5.

    Parameters
    ----------
    ka, kb : float
        Cantilever stiffnesses of the front and rear halves [N/m].
    a, b : float
        Distances from the load (axle seat) to the front and rear supports [m], L = a + b.

    Notes
    -----
    keq = ka kb L^2 / (ka a^2 + kb b^2). It follows from the reactions Ra = b F / L,
    Rb = a F / L and the axle deflection v = (b Ra / ka + a Rb / kb) / L of a rigid centre
    section, so it holds whether or not ka and kb include that section's rotation.
    """
    _positive(ka=ka, kb=kb, a=a, b=b)
    span = a + b
    return ka * kb * span**2 / (ka * a**2 + kb * b**2)


def simply_supported_stiffness(E: float, I: float, a: float, b: float) -> float:
    """Stiffness at the load of a simply supported prismatic beam, Kat (2012) Eq B.7, B.8.

    Parameters
    ----------
    E, I : float
        Young's modulus [Pa] and second moment [m^4].
    a, b : float
        Distances from the load to the two supports [m], L = a + b.

    Notes
    -----
    v = P b a (L^2 - b^2 - a^2) / (6 L E I) (Eq B.7), so k = 6 L E I / (b a (L^2 - b^2 - a^2))
    (Eq B.8); with a = b = L/2 this is Eq B.6, k = 48 E I / L^3.

    Examples
    --------
    >>> round(simply_supported_stiffness(207e9, 1.7e-8, 0.5, 0.5))
    168912
    """
    _positive(E=E, I=I, a=a, b=b)
    span = a + b
    return 6.0 * span * E * I / (b * a * (span**2 - b**2 - a**2))


def simply_supported_slope(E: float, I: float, a: float, b: float, force: float) -> float:
    """Slope of a simply supported beam at its load, Kat (2012) App. B.

    Notes
    -----
    v' = -F b (L^2 - b^2 - 3 a^2) / (6 L E I), with a the distance to the support the slope is
    measured from.
    """
    _positive(E=E, I=I, a=a, b=b)
    span = a + b
    return -force * b * (span**2 - b**2 - 3.0 * a**2) / (6.0 * span * E * I)


def simply_supported_cantilevers(
    E: float, I: float, a: float, b: float, include_rotation: bool = True
) -> tuple[float, float]:
    """Split a simply supported beam at its load into two cantilevers, Kat (2012) App. B.

    Parameters
    ----------
    E, I, a, b : float
        As :func:`simply_supported_stiffness`.
    include_rotation : bool
        Include the initial rotation theta of the section under the load (the beam's slope
        there). Without it the cantilevers are the clamped 3 E I / a^3 and 3 E I / b^3.

    Returns
    -------
    (ka, kb) : tuple of float
        Reaction per load-point deflection of the side of length a and of length b [N/m].

    Notes
    -----
    Reactions Ra = b F / L, Rb = a F / L. A cantilever of length a clamped at the load with
    rotation theta deflects v = Ra a^3 / (3 E I) - theta a, the other side
    v = Rb b^3 / (3 E I) + theta b, so ka = Ra / v, kb = Rb / v. With theta, B.4 and B.5 both
    give Eq B.8; without it only B.5 does, which is why the thesis uses B.5.
    """
    _positive(E=E, I=I, a=a, b=b)
    if not include_rotation:
        return 3.0 * E * I / a**3, 3.0 * E * I / b**3
    span, force = a + b, 1.0
    theta = simply_supported_slope(E, I, a, b, force)
    ra, rb = b * force / span, a * force / span
    va = ra * a**3 / (3.0 * E * I) - theta * a
    vb = rb * b**3 / (3.0 * E * I) + theta * b
    return ra / va, rb / vb


def stack_sections(reaches: Sequence[float], root: float, tip: float) -> list[tuple[float, int]]:
    """Prismatic sections of one half of a blade stack, Kat (2012) App. B.

    Parameters
    ----------
    reaches : sequence of float
        For each blade, how far it reaches from the axle centre [m] (``math.inf`` for a blade
        that runs past the load point).
    root : float
        Where the cantilever starts [m]: half the clamp length (0 with no clamping).
    tip : float
        The load point, the hanger contact [m].

    Returns
    -------
    list of (length, blades)
        Sections from root to tip; a section's blade count is the number of blades that
        reach past its outer end (blade ends are section boundaries).
    """
    if not 0.0 <= root < tip:
        raise GeometryError(f"need 0 <= root < tip, got root={root!r}, tip={tip!r}")
    inside = {float(r) for r in reaches if root < r < tip}
    points = sorted(inside | {root, tip})
    sections = []
    for start, end in itertools.pairwise(points):
        blades = sum(1 for r in reaches if r >= end)
        if blades == 0:
            raise GeometryError(f"no blade reaches {end!r} m: the stack ends before the load")
        sections.append((end - start, blades))
    return sections


def stack_stiffness(
    E: float,
    width: float,
    thickness: float,
    reaches: Sequence[float],
    root: float,
    tip: float,
    regime: str,
) -> float:
    """Cantilever stiffness of one half of a blade stack in the solid or layered regime.

    Notes
    -----
    Kat (2012) App. B: the half from the clamp edge (``root``) to the hanger (``tip``) is cut
    into prismatic sections where blades end (:func:`stack_sections`), each with
    I = b (h n)^3 / 12 (solid: no slip) or I = n b h^3 / 12 (layered: no friction), and
    :func:`cantilever_stiffness` superposes them (Eq B.1, B.2).
    """
    if regime not in REGIMES:
        raise GeometryError(f"regime must be one of {REGIMES}, got {regime!r}")
    moment = solid_second_moment if regime == "solid" else layered_second_moment
    sections = stack_sections(reaches, root, tip)
    return cantilever_stiffness(
        E, [(length, moment(width, thickness, n)) for length, n in sections]
    )
