"""Tests of the Appendix B stiffness models of Kat (2012)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.beam import (
    FULL_LENGTH,
    SAE_FACTOR_ALL_FULL_LENGTH,
    cantilever_stiffness,
    combine_parallel,
    combine_sae,
    layered_second_moment,
    sae_layered_stiffness,
    simply_supported_cantilevers,
    simply_supported_slope,
    simply_supported_stiffness,
    solid_second_moment,
    stack_sections,
    stack_stiffness,
)
from rigdaq.errors import GeometryError

# The Appendix B example.
A, B, L, F, E, I = 0.7, 0.3, 1.0, 1000.0, 207e9, 1.7e-8


def _unit_load(E: float, sections: list[tuple[float, float]]) -> float:
    """Closed form k = 3 E / sum_j (u_j^3 - v_j^3) / I_j, distances measured from the load."""
    total, tip_side = 0.0, 0.0
    for length, inertia in reversed(sections):
        root_side = tip_side + length
        total += (root_side**3 - tip_side**3) / inertia
        tip_side = root_side
    return 3.0 * E / total


def test_b8_example_values() -> None:
    k = simply_supported_stiffness(E, I, A, B)
    deflection = F * B * A * (L**2 - B**2 - A**2) / (6 * L * E * I)  # Eq B.7
    assert k == pytest.approx(F / deflection, rel=1e-12)
    assert k == pytest.approx(3 * L * E * I / (A**2 * B**2), rel=1e-12)


def test_b6_symmetric() -> None:
    assert simply_supported_stiffness(E, I, 0.5, 0.5) == pytest.approx(48 * E * I / L**3)


def test_b4_and_b5_equal_b8_with_initial_rotation() -> None:
    ka, kb = simply_supported_cantilevers(E, I, A, B, include_rotation=True)
    exact = simply_supported_stiffness(E, I, A, B)
    assert combine_parallel(ka, kb) == pytest.approx(exact, rel=1e-12)
    assert combine_sae(ka, kb, A, B) == pytest.approx(exact, rel=1e-12)


def test_without_rotation_b4_is_wrong_and_b5_still_right() -> None:
    ka, kb = simply_supported_cantilevers(E, I, A, B, include_rotation=False)
    assert ka == pytest.approx(3 * E * I / A**3)
    assert kb == pytest.approx(3 * E * I / B**3)
    exact = simply_supported_stiffness(E, I, A, B)
    assert combine_sae(ka, kb, A, B) == pytest.approx(exact, rel=1e-12)
    parallel = combine_parallel(ka, kb)
    assert parallel == pytest.approx(3 * E * I * (1 / A**3 + 1 / B**3))
    assert parallel / exact > 1.7  # 421.8 vs 239.4 kN/m


def test_slope_at_load_and_reactions() -> None:
    # Slope by a central difference of the exact deflection line v(x) under the load.
    def deflection(x: float) -> float:
        # Left of the load, x from the support at distance A: v = F B x (L^2 - B^2 - x^2)/(6 L E I)
        return F * B * x * (L**2 - B**2 - x**2) / (6 * L * E * I)

    h = 1e-6
    slope = (deflection(A + h) - deflection(A - h)) / (2 * h)
    assert simply_supported_slope(E, I, A, B, F) == pytest.approx(-slope, rel=1e-6)


def test_prismatic_cantilever() -> None:
    assert cantilever_stiffness(E, [(0.5, I)]) == pytest.approx(3 * E * I / 0.5**3, rel=1e-12)
    # Splitting a prismatic beam into sections changes nothing.
    split = [(0.1, I), (0.25, I), (0.15, I)]
    assert cantilever_stiffness(E, split) == pytest.approx(3 * E * I / 0.5**3, rel=1e-12)


sections = st.lists(st.tuples(st.floats(0.01, 1.0), st.floats(1e-9, 1e-6)), min_size=1, max_size=8)


@settings(max_examples=100, deadline=None)
@given(sections)
def test_superposition_equals_unit_load_closed_form(parts: list[tuple[float, float]]) -> None:
    assert cantilever_stiffness(E, parts) == pytest.approx(_unit_load(E, parts), rel=1e-10)


@settings(max_examples=50, deadline=None)
@given(sections, st.floats(1.01, 10.0))
def test_stiffer_root_gives_stiffer_cantilever(
    parts: list[tuple[float, float]], factor: float
) -> None:
    stiffer = [(parts[0][0], parts[0][1] * factor), *parts[1:]]
    assert cantilever_stiffness(E, stiffer) > cantilever_stiffness(E, parts)


def test_stepped_cantilever_by_hand() -> None:
    # Root section I2 = 2I of length 0.2, tip section I of length 0.3.
    k = cantilever_stiffness(E, [(0.2, 2 * I), (0.3, I)])
    compliance = (0.3**3 / (3 * E * I)) + (0.5**3 - 0.3**3) / (3 * E * 2 * I)
    assert k == pytest.approx(1 / compliance, rel=1e-12)


def test_second_moments() -> None:
    b, h = 0.076, 0.014
    assert solid_second_moment(b, h, 1) == pytest.approx(b * h**3 / 12)
    assert layered_second_moment(b, h, 8) == pytest.approx(8 * b * h**3 / 12)
    assert solid_second_moment(b, h, 8) == pytest.approx(64 * layered_second_moment(b, h, 8))


def test_sae_b3_and_stiffening_factor() -> None:
    i_total = layered_second_moment(0.076, 0.014, 8)
    k = sae_layered_stiffness(E, i_total, 0.45, 1.25)
    assert k == pytest.approx(2 * E * i_total / 0.45**3 * 1.25)
    # All blades full length: SF = 1.5 turns Eq B.3 into the prismatic 3 E I / l^3.
    prismatic = sae_layered_stiffness(E, i_total, 0.45, SAE_FACTOR_ALL_FULL_LENGTH)
    assert prismatic == pytest.approx(cantilever_stiffness(E, [(0.45, i_total)]))


def test_bad_geometry_is_refused() -> None:
    with pytest.raises(GeometryError, match="section_length"):
        cantilever_stiffness(E, [(0.0, I)])
    with pytest.raises(GeometryError, match="at least one"):
        cantilever_stiffness(E, [])
    with pytest.raises(GeometryError, match="a must be"):
        simply_supported_stiffness(E, I, -0.1, 0.3)
    with pytest.raises(GeometryError, match="kb"):
        combine_sae(1.0, 0.0, A, B)


def test_stack_sections_cut_where_blades_end() -> None:
    reaches = [FULL_LENGTH, FULL_LENGTH, 0.3, 0.2]
    sections = stack_sections(reaches, 0.05, 0.5)
    assert [n for _, n in sections] == [4, 3, 2]
    assert [length for length, _ in sections] == pytest.approx([0.15, 0.1, 0.2])
    # A blade ending inside the clamp or past the load is no section boundary.
    assert stack_sections([FULL_LENGTH, 0.6, 0.04], 0.05, 0.5) == [(0.45, 2)]
    with pytest.raises(GeometryError, match="no blade reaches"):
        stack_sections([0.3], 0.0, 0.5)
    with pytest.raises(GeometryError, match="root"):
        stack_sections([FULL_LENGTH], 0.5, 0.5)


def test_stack_stiffness_regimes() -> None:
    b, h = 0.076, 0.014
    prismatic = [FULL_LENGTH] * 3
    layered = stack_stiffness(E, b, h, prismatic, 0.0, 0.5, "layered")
    solid = stack_stiffness(E, b, h, prismatic, 0.0, 0.5, "solid")
    assert layered == pytest.approx(3 * E * (3 * b * h**3 / 12) / 0.5**3, rel=1e-12)
    assert solid == pytest.approx(9 * layered, rel=1e-12)
    with pytest.raises(GeometryError, match="regime"):
        stack_stiffness(E, b, h, prismatic, 0.0, 0.5, "glued")
