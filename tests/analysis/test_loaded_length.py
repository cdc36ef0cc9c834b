"""Loaded-length scaling, Kat (2012) Eq 3.6 and 3.8, Table 2.1."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigdaq.analysis.epls import ElasticNonlinear
from rigdaq.analysis.loaded_length import TABLE_2_1, predict_layout, scale_stiffness
from rigdaq.errors import ConfigError, GeometryError

E, I = 207e9, 1.7e-8


def eq_3_6(a: float, b: float) -> float:
    """Simply supported beam stiffness, negative by the compression convention."""
    length = a + b
    return 6 * length * E * I / (a * b * (b**2 + a**2 - length**2))


lengths = st.floats(0.1, 1.0)


@settings(max_examples=100, deadline=None)
@given(a1=lengths, b1=lengths, a2=lengths, b2=lengths)
def test_eq_3_8_is_eq_3_6_ratio(a1: float, b1: float, a2: float, b2: float) -> None:
    assert scale_stiffness(eq_3_6(a1, b1), a1, b1, a2, b2) == pytest.approx(eq_3_6(a2, b2))


def test_symmetric_beam_is_48_EI_over_L3() -> None:  # Eq B.6 as an independent check
    assert -eq_3_6(0.5, 0.5) == pytest.approx(48 * E * I / 1.0**3)
    assert scale_stiffness(1.0, 0.5, 0.5, 0.25, 0.25) == pytest.approx(8.0)


def test_identity_when_layouts_equal() -> None:
    for a, b in TABLE_2_1.values():
        assert scale_stiffness(1.55e6, a, b, a, b) == pytest.approx(1.55e6, rel=1e-15)


def test_table_2_1_loaded_lengths() -> None:
    lengths_mm = {name: round((a + b) * 1000) for name, (a, b) in TABLE_2_1.items()}
    assert lengths_mm["Normal"] == 988
    assert lengths_mm["Min"] == 828
    assert lengths_mm["Pos3"] == 948  # Decision: the printed 908 is a typo
    assert lengths_mm["Pos5"] == 1048


def test_predict_layout_scales_stiffnesses_only() -> None:
    model = ElasticNonlinear(4.5e6, 1.55e6, 1.2e6, 0.87)
    short = predict_layout(model, "Normal", "Min")
    assert isinstance(short, ElasticNonlinear)
    assert short.fy == model.fy
    ratio = short.kL / model.kL
    assert ratio == pytest.approx(eq_3_6(0.430, 0.398) / eq_3_6(0.510, 0.478))
    assert short.k / model.k == pytest.approx(ratio)
    assert short.kUL / model.kUL == pytest.approx(ratio)
    assert 1.5 < predict_layout(model, "Pos5", "Min").kL / model.kL < 2.5  # about 2x (digest 0)
    back = predict_layout(short, "Min", "Normal")
    assert back.kL == pytest.approx(model.kL)
    assert predict_layout({"k": 1.0, "kL": 1.0, "kUL": 1.0}, (0.5, 0.5), (0.25, 0.25))["k"] == (
        pytest.approx(8.0)
    )


def test_bad_layouts_refused() -> None:
    with pytest.raises(ConfigError):
        predict_layout({"k": 1.0, "kL": 1.0, "kUL": 1.0}, "Pos9", "Normal")
    with pytest.raises(GeometryError):
        scale_stiffness(1.0, 0.0, 0.5, 0.5, 0.5)
