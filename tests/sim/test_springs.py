"""Spring plants of another kind (rigdaq.sim.springs): closed forms, limits, energy, hook."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigdaq.commands.stiffness import load_spring, stiffness_rows
from rigdaq.config.truth import BoucWenTruth, StickSlipTruth, SuspensionTruth, load_truth
from rigdaq.errors import ConfigError
from rigdaq.sim.hangers import HangerContacts, hanger_loads
from rigdaq.sim.plant import LeafSpringPlant
from rigdaq.sim.springs import BoucWenSpring, StickSlipSpring, loop_energy

ROOT = Path(__file__).resolve().parents[2]
BW = BoucWenSpring(4.5e6, 0.32, 365.0, 365.0)
SS = StickSlipSpring(1.31e6, 4.5e6, 7, friction=0.1, preload=400.0)


def _cycle(amplitude: float, offset: float = 0.0, n: int = 4001) -> np.ndarray:
    t = np.linspace(0.0, 2.0, n)
    return offset + amplitude * np.sin(2 * np.pi * t)


def test_bouc_wen_virgin_loading_closed_form() -> None:
    """n = 1 from z = 0: z = (1 - exp(-(beta + gamma) |x|)) / (beta + gamma)."""
    x = np.linspace(0.0, -0.03, 301)
    c = BW.beta + BW.gamma
    z = -(1.0 - np.exp(-c * np.abs(x))) / c
    expected = BW.alpha * BW.k * x + (1 - BW.alpha) * BW.k * z
    np.testing.assert_allclose(BW.force(x), expected, rtol=1e-12, atol=1e-6)


def test_bouc_wen_exact_for_any_sampling() -> None:
    """Between the same turning points, 8 times finer sampling gives the same forces."""
    knots = [0.0, -0.03, -0.01, -0.025, -0.002, -0.02]
    coarse = np.concatenate([np.linspace(a, b, 11)[:-1] for a, b in itertools.pairwise(knots)])
    fine = np.concatenate([np.linspace(a, b, 81)[:-1] for a, b in itertools.pairwise(knots)])
    np.testing.assert_allclose(BW.force(fine)[::8], BW.force(coarse), rtol=1e-9, atol=1e-6)


def test_stick_slip_single_interface_loop_area_closed_form() -> None:
    """One Jenkins element, constant slip force c: loop area 4 c (A - c / k1)."""
    c, k1 = 500.0, 3.0e6
    s = StickSlipSpring(1.0e6, 1.0e6 + k1, 1, friction=0.0, preload=c)
    a = 0.01
    x = _cycle(a, n=80001)
    half = x.size // 2
    area = loop_energy(x[half:], s.force(x)[half:])
    assert area == pytest.approx(4 * c * (a - c / k1), rel=1e-3)


@pytest.mark.parametrize("spring", [BW, SS], ids=["bouc-wen", "stick-slip"])
def test_energy_dissipated_per_cycle_is_positive(spring: BoucWenSpring | StickSlipSpring) -> None:
    x = _cycle(0.015, -0.02)
    half = x.size // 2
    assert loop_energy(x[half:], spring.force(x)[half:]) > 50.0


@pytest.mark.parametrize(
    "spring, stiffness",
    [
        (StickSlipSpring(1.31e6, 4.5e6, 7, friction=0.0, preload=0.0), 1.31e6),
        (StickSlipSpring(1.31e6, 4.5e6, 7, friction=1e9, preload=1e9), 4.5e6),
        (BoucWenSpring(4.5e6, 0.32, 0.0, 0.0), 4.5e6),
        (BoucWenSpring(4.5e6, 1.0, 365.0, 365.0), 4.5e6),
    ],
    ids=["no-friction", "stuck", "bw-no-hysteresis", "bw-alpha-1"],
)
def test_limits_are_elastic(spring: BoucWenSpring | StickSlipSpring, stiffness: float) -> None:
    x = _cycle(0.015, -0.02)
    np.testing.assert_allclose(spring.force(x), stiffness * x, rtol=1e-9, atol=1e-6)
    assert loop_energy(x, spring.force(x)) == pytest.approx(0.0, abs=1e-6)


@given(st.integers(1, 4000), st.floats(1e-3, 0.03), st.floats(-0.03, 0.0))
def test_any_split_of_a_history_gives_the_same_force(cut: int, amp: float, off: float) -> None:
    x = _cycle(amp, off)
    for spring in (BW, SS):
        stepper = spring.stepper()
        parts = np.concatenate([stepper.advance(x[:cut]), stepper.advance(x[cut:])])
        np.testing.assert_array_equal(parts, spring.force(x))


def test_odd_symmetry() -> None:
    x = _cycle(0.015, -0.02)
    for spring in (BW, SS):
        np.testing.assert_allclose(spring.force(-x), -spring.force(x), atol=1e-6)


def test_bad_parameters_refused() -> None:
    with pytest.raises(ConfigError, match="beta"):
        BoucWenSpring(4.5e6, 0.3, 1.0, 2.0)
    with pytest.raises(ConfigError, match="k_stick"):
        StickSlipSpring(2e6, 1e6, 7)


def test_sim_files_select_the_plants() -> None:
    bw = load_truth(ROOT / "rigs/sim/multileaf-boucwen.sim.yaml")
    ss = load_truth(ROOT / "rigs/sim/multileaf-stickslip.sim.yaml")
    assert isinstance(bw.spring, BoucWenTruth) and isinstance(ss.spring, StickSlipTruth)
    x = _cycle(0.015, -0.02)
    np.testing.assert_array_equal(LeafSpringPlant(bw.spring).advance(x), BW.force(x))
    plant = LeafSpringPlant(ss.spring)
    assert isinstance(plant.model, StickSlipSpring) and plant.model.interfaces == 7


def test_stick_slip_layered_stiffness_is_the_blade_stacks() -> None:
    """rigs/sim/multileaf-stickslip.sim.yaml's k_layered = Appendix B, no clamping."""
    truth = load_truth(ROOT / "rigs/sim/multileaf-stickslip.sim.yaml").spring
    assert isinstance(truth, StickSlipTruth)
    stack = load_spring((ROOT / "rigs/sim" / truth.blades).resolve())
    assert truth.interfaces == stack.blade_count - 1
    row = next(r for r in stiffness_rows(stack) if r.clamping == "none" and r.regime == "layered")
    assert truth.k_layered == pytest.approx(abs(row.combined), rel=1e-4)


def test_hanger_friction_closed_form_and_limits() -> None:
    """Compressing and extending through the same x differ by 2 mu |Fz| in each Fx; mu = 0
    is Model 2 exactly; any split into blocks gives the same loads."""
    mu = 0.05
    s = SuspensionTruth(lf=0.51, lr=0.478, friction=mu)
    x = np.concatenate([np.linspace(0.0, -0.03, 301), np.linspace(-0.03, 0.0, 301)[1:]])
    fs = 1.5e6 * x
    loads = HangerContacts(s).loads(fs, x)
    plain = hanger_loads(fs, x, s)
    down, up = 150, 450  # the same x = -0.015 m, compressing and extending
    assert x[down] == pytest.approx(x[up])
    for side in ("front", "rear"):
        got, ref = getattr(loads, side), getattr(plain, side)
        np.testing.assert_allclose(got[:, 2], ref[:, 2])
        width = abs(got[down, 0] - got[up, 0])
        assert width == pytest.approx(2 * mu * abs(ref[down, 2]), rel=1e-9)
    none = HangerContacts(SuspensionTruth(lf=0.51, lr=0.478)).loads(fs, x)
    np.testing.assert_array_equal(none.front, plain.front)
    c = HangerContacts(s)
    parts = [c.loads(fs[i : i + 7], x[i : i + 7]).front for i in range(0, x.size, 7)]
    np.testing.assert_allclose(np.concatenate(parts), loads.front)
