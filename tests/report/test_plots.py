"""The report plots render: PNG files that exist, are non-empty and have the expected size."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from rigdaq.errors import SignalError
from rigdaq.report import plots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


@pytest.fixture(scope="module")
def record() -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 8.0, 801)
    x = -0.03 + 0.03 * np.sin(2 * np.pi * 0.25 * t)
    force = 1.3e6 * x + 2e3 * np.cos(2 * np.pi * 0.25 * t)
    loads = np.column_stack([np.sin(t + i) * 10 ** (i % 3) for i in range(6)])
    return {"t": t, "x": x, "force": force, "loads": loads}


def _check(path: Path, size: tuple[float, float], dpi: int = plots.DEFAULT_DPI) -> None:
    assert path.is_file()
    assert path.stat().st_size > 1000
    assert _png_size(path) == (round(size[0] * dpi), round(size[1] * dpi))


def test_force_displacement(tmp_path: Path, record: dict[str, np.ndarray]) -> None:
    out = plots.force_displacement(
        tmp_path / "fd.png",
        record["x"],
        record["force"],
        model_force={"elastic-nonlinear": record["force"] * 1.02},
        layered=(1.5e6, 1.2e6),
    )
    _check(out, plots.DEFAULT_SIZE)


def test_time_histories_custom_size(tmp_path: Path, record: dict[str, np.ndarray]) -> None:
    out = plots.time_histories(
        tmp_path / "th.png",
        record["t"],
        {"measured": record["force"], "model": record["force"] * 0.98},
        size=(6.0, 3.0),
        dpi=80,
    )
    _check(out, (6.0, 3.0), 80)


def test_error_history(tmp_path: Path, record: dict[str, np.ndarray]) -> None:
    m = record["force"]
    out = plots.error_history(
        tmp_path / "err.png",
        record["t"],
        m,
        {"model": m * 1.01},
        relative_error={"model": np.full_like(m, 1.0)},
    )
    _check(out, plots.DEFAULT_SIZE)
    _check(plots.error_history(tmp_path / "e1.png", record["t"], m, {"a": m}), plots.DEFAULT_SIZE)


def test_six_component_loads(tmp_path: Path, record: dict[str, np.ndarray]) -> None:
    loads = record["loads"]
    out = plots.six_component_loads(
        tmp_path / "6c.png", record["t"], loads, -loads, predicted_front=loads * 0.9
    )
    _check(out, (11.0, 12.0))


def test_calibration_plots(tmp_path: Path) -> None:
    ref = np.linspace(-39_639.0, 19_819.6, 300)
    cell = ref * 1.001 + 5.0
    _check(plots.calibration(tmp_path / "cal.png", ref, cell), plots.DEFAULT_SIZE)
    out = plots.calibration_error(tmp_path / "calerr.png", ref, {"minimax": cell - ref})
    _check(out, plots.DEFAULT_SIZE)
    offsets = 80.0 * np.exp(-np.arange(70) / 15.0)
    out = plots.shakedown_offsets(tmp_path / "shake.png", offsets, tolerance=5.0)
    _check(out, plots.DEFAULT_SIZE)


def test_bad_input_is_refused(tmp_path: Path, record: dict[str, np.ndarray]) -> None:
    with pytest.raises(SignalError, match="differ in length"):
        plots.force_displacement(tmp_path / "x.png", record["x"], record["force"][:-1])
    with pytest.raises(SignalError, match=r"\(801, 6\)"):
        plots.six_component_loads(tmp_path / "y.png", record["t"], record["loads"][:, :5], [])
    assert not (tmp_path / "x.png").exists()
