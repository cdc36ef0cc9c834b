"""Conversion chain against the closed forms of Kat (2012) App. A, and the tare step."""

from __future__ import annotations

import numpy as np
import pytest

from rigdaq.bus.pipeline import Converter, SixAxisSpec
from rigdaq.bus.samples import SampleDecoder
from rigdaq.canmodel.frames import Frames
from rigdaq.errors import CalibrationError, ConfigError
from rigdaq.loadcell.bridge import ratio_from_strain
from rigdaq.loadcell.sixaxis import SixAxisGeometry

from .conftest import interleave, rig_config, sample_frames

FRONT = ("L1", "L2", "L3", "L4", "L5", "L6")
REAR = ("L7", "L8", "L9", "L10", "L12", "L13")
CELLS = FRONT + REAR
E = (
    np.array([207.09, 192, 200.41, 211.54, 211.34, 208.4, 210, 211.5, 211, 210.4, 211, 211.35])
    * 1e9
)
A = (
    np.array(
        [
            1.0754,
            1.0754,
            1.0421,
            0.9604,
            0.9614,
            0.9751,
            0.9851,
            0.9496,
            0.9712,
            0.9752,
            0.9545,
            0.9487,
        ]
    )
    * 1e-4
)
GEOM = SixAxisGeometry.symmetric(0.045, 0.035, 0.0825)


def _converter() -> Converter:
    specs = [SixAxisSpec("front", GEOM, FRONT), SixAxisSpec("rear", GEOM.matrix, REAR)]
    return Converter(CELLS, 2.1, 0.3, E, A, specs)


def test_chain_matches_closed_forms() -> None:
    rng = np.random.default_rng(1)
    r = rng.uniform(-3e-3, 3e-3, (50, 12))
    cols = {c: r[:, i] for i, c in enumerate(CELLS)}
    cols |= {"displacement": np.linspace(-0.1, 0.1, 50), "actuator_force": np.full(50, 1e3)}
    out = _converter().convert(cols)
    eps = 2 * r / (2.1 * 1.3)
    np.testing.assert_allclose(out.strain, eps, rtol=1e-15)
    np.testing.assert_allclose(out.force_raw, eps * E * A, rtol=1e-14)
    x = out.force[:, :6]
    d1, d2, d3 = 0.045, 0.035, 0.0825
    expect = np.column_stack(
        [
            x[:, 0] + x[:, 1],
            x[:, 2],
            x[:, 3] + x[:, 4] + x[:, 5],
            d2 * x[:, 2] - d1 * x[:, 4] + d1 * x[:, 5],
            -d2 * (x[:, 0] + x[:, 1]) + d3 * x[:, 3] - d3 * (x[:, 4] + x[:, 5]),
            -d1 * x[:, 0] + d1 * x[:, 1] + d2 * x[:, 2],
        ]
    )
    np.testing.assert_allclose(out.loads["front"], expect, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out.loads["rear"], GEOM.equivalent_loads(out.force[:, 6:]))
    assert out.displacement[-1] == 0.1 and out.actuator_force[0] == 1e3
    assert out.cell("L4").tolist() == out.force[:, 3].tolist()


def test_applied_load_recovered_eq_a4_vs_a5() -> None:
    """Eq A.6 cell forces of a known load, turned into bridge ratios, come back as Eq A.4."""
    t = np.linspace(0, 1, 40)
    fa = np.column_stack([200 * np.sin(6 * t), 150 * np.sin(6 * t), 2000 * np.sin(6 * t)])
    point = [0.0, 0.001, 0.085]
    x = GEOM.cell_forces(fa, point)
    conv = _converter()
    cols = {}
    for i, c in enumerate(FRONT + REAR):
        f = x[:, i % 6]
        cols[c] = ratio_from_strain(f / (E[i] * A[i]), 2.1, 0.3)
    out = conv.convert(cols | {"displacement": t, "actuator_force": t})
    np.testing.assert_allclose(out.loads["front"], GEOM.applied_loads(fa, point), atol=1e-8)


def test_tare_zeroes_own_mass_and_keeps_raw() -> None:
    rng = np.random.default_rng(2)
    own = rng.uniform(-1e-4, 1e-4, 12)
    rest = {c: own[i] + rng.normal(0, 1e-8, 200) for i, c in enumerate(CELLS)}
    rest |= {"displacement": np.zeros(200), "actuator_force": np.zeros(200)}
    rest["L3"][5] = np.nan  # an incomplete sample does not spoil the tare
    conv = _converter()
    offsets = conv.tare(rest)
    np.testing.assert_allclose(offsets, own * 2 / (2.1 * 1.3) * E * A, rtol=1e-3)
    out = conv.convert(rest)
    assert np.nanmax(np.abs(np.nanmean(out.force, axis=0))) < 1e-9
    diff = np.delete(out.force_raw - out.force, 5, axis=0)
    np.testing.assert_allclose(diff, np.broadcast_to(offsets, (199, 12)))
    assert np.max(np.abs(np.nanmean(out.loads["front"][:, :3], axis=0))) < 1e-2
    conv.clear_tare()
    assert (conv.tare_offsets == 0).all()
    with pytest.raises(CalibrationError, match="L1"):
        conv.tare({**rest, "L1": np.full(200, np.nan)})


def test_bad_configuration() -> None:
    with pytest.raises(ConfigError):
        Converter(CELLS, 2.1, 0.3, E, A, [SixAxisSpec("front", GEOM, ("L1",) * 5 + ("L99",))])
    with pytest.raises(CalibrationError, match="area"):
        Converter(CELLS, 2.1, 0.3, E, np.zeros(12))
    with pytest.raises(ConfigError, match="6x6"):
        Converter(CELLS, 2.1, 0.3, E, A, [SixAxisSpec("front", np.eye(5), FRONT)])


def test_frames_to_loads_end_to_end(encoder) -> None:
    """DBC frames -> block decode -> align -> convert equals cantools decoding per frame."""
    frames = sample_frames(encoder, np.arange(300))
    block = Frames.from_messages(list(interleave(frames, encoder)))
    dec = SampleDecoder(rig_config("x"))
    samples = dec.process({"rig": block}, flush=True)
    assert samples.complete.all() and len(samples) == 300
    out = _converter().convert(samples)
    db = encoder.decoder.db
    ref = np.column_stack(
        [
            [db.get_message_by_name(m).decode(bytes(row))[s] for row in frames[m][0]]
            for m in ("BRIDGE_F1", "BRIDGE_F2", "BRIDGE_F3", "BRIDGE_R1", "BRIDGE_R2", "BRIDGE_R3")
            for s in ("ch_a", "ch_b")
        ]
    )
    np.testing.assert_array_equal(out.ratio, ref)
    np.testing.assert_allclose(out.force_raw, 2 * ref / (2.1 * 1.3) * E * A, rtol=1e-14)
