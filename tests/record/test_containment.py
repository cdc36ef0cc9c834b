"""Names from files are data: crafted recordings and rig files cannot write or read outside
their directories, and refusals print one short line.

The hostile recordings are written with the ``mcap`` package's own Writer from a real run's
records, with the names in their metadata changed as an attacker would.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from mcap.records import Channel, Metadata, Schema
from mcap.writer import Writer

from rigdaq.cli import main
from rigdaq.config import load_rig
from rigdaq.errors import ConfigError
from rigdaq.record.mcap_reader import McapRunReader
from rigdaq.record.message_runs import MessageRun
from rigdaq.record.run import RunDir

from .conftest import ROOT
from .damage_tools import snapshot

Meta = dict[str, dict[str, str]]


def _craft(src: Path, dst: Path, edit: Callable[[Meta], Meta]) -> None:
    """Copy a recording record by record with the mcap Writer, its metadata edited."""
    records = list(McapRunReader(src).records())
    meta: Meta = {}
    for r in records:
        if isinstance(r, Metadata) and r.name != "rigdaq.event":
            meta[r.name] = dict(r.metadata)
    with open(dst, "wb") as f:
        w = Writer(f)
        w.start(profile="rigdaq")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for name, data in edit(meta).items():
            w.add_metadata(name, data)
        for r in records:
            if isinstance(r, Schema) and r.id not in schemas:
                schemas[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.id not in channels:
                channels[r.id] = w.register_channel(
                    r.topic, r.message_encoding, schemas[r.schema_id], r.metadata
                )
            elif isinstance(r, Metadata) and r.name == "rigdaq.event":
                w.add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, MessageRun):
                for i in range(len(r)):
                    w.add_message(
                        channels[r.channel.id],
                        int(r.log_time[i]),
                        r.payload[i].tobytes(),
                        int(r.log_time[i]),
                        int(r.sequence[i]),
                    )
        w.finish()


def _rig(meta: Meta) -> dict:  # type: ignore[type-arg]
    data: dict = yaml.safe_load(meta["rig"]["yaml"])  # type: ignore[type-arg]
    return data


def _hostile_bus(meta: Meta) -> Meta:
    rig = _rig(meta)
    rig["can"]["buses"]["../../../escaped"] = rig["can"]["buses"].pop("rig")
    meta["rig"]["yaml"] = yaml.safe_dump(rig)
    meta["dbc/../../../escaped"] = meta.pop("dbc/rig")
    return meta


def _hostile_cell(meta: Meta) -> Meta:
    rig = _rig(meta)
    rig["loadcells"]["front"]["cells"]["X2"] = "../../../escaped"
    meta["rig"]["yaml"] = yaml.safe_dump(rig)
    meta["calibration/../../../escaped"] = meta.pop("calibration/L2")
    return meta


def _hostile_matrix(meta: Meta) -> Meta:
    rig = _rig(meta)
    rig["loadcells"]["../../../escaped"] = rig["loadcells"].pop("rear")
    rig["loadcells"]["../../../escaped"]["matrix"] = "x.yaml"
    meta["rig"]["yaml"] = yaml.safe_dump(rig)
    meta["matrix/../../../escaped"] = {"yaml": "rigdaq: matrix6/1"}
    return meta


def _unused_hostile_record(meta: Meta) -> Meta:
    meta["calibration/../../../escaped"] = dict(meta["calibration/L2"])
    meta["dbc/../../../escaped2"] = dict(meta["dbc/rig"])
    return meta


@pytest.mark.parametrize(
    ("edit", "status"),
    [(_hostile_bus, 2), (_hostile_cell, 2), (_hostile_matrix, 2), (_unused_hostile_record, 0)],
)
def test_crafted_recording_writes_only_inside_its_run(
    live_run: RunDir,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    edit: Callable[[Meta], Meta],
    status: int,
) -> None:
    run = tmp_path / "a" / "b" / "run"
    run.mkdir(parents=True)
    _craft(live_run.mcap, run / "run.mcap", edit)
    before = snapshot(tmp_path)
    assert main(["process", str(run)]) == status
    err = capsys.readouterr().err
    after = snapshot(tmp_path)
    new = set(after) - set(before)
    # the run's own directory, and the recordings directory's run catalog (a fixed name)
    assert all(p.startswith("a/b/run/") or p == "a/b/catalog.sqlite" for p in new), new
    assert not any("escaped" in p for p in after)
    if status:
        assert "not a name" in err and len(err.splitlines()) == 1 and not new
    assert main(["recover", str(run)]) == 2  # finished: nothing to recover, nothing written
    assert snapshot(tmp_path) == after


@pytest.fixture()
def rig_copy(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "calibration", tmp_path / "calibration")
    rigs = tmp_path / "rigs"
    rigs.mkdir()
    shutil.copy(ROOT / "rigs" / "rigdaq.dbc", rigs)
    text = (ROOT / "rigs" / "multileaf-spring-only.yaml").read_text()
    (rigs / "rig.yaml").write_text(text.replace("simulation:", "# simulation:"))
    return rigs / "rig.yaml"


@pytest.mark.parametrize(
    ("position", "cell"),
    [
        ("X2", "/some/dir/L2"),
        ("X2", "../calibration/L2"),
        ("Y", "./L2"),
        ("Y", "l2"),  # the same file as L2 (X2) on a case-blind file system
        ("Y", "L2.yaml"),
        ("Y", "L" + "2" * 80),
    ],
)
def test_cell_names_and_aliases_are_refused(
    rig_copy: Path, capsys: pytest.CaptureFixture[str], position: str, cell: str
) -> None:
    data = yaml.safe_load(rig_copy.read_text())
    data["loadcells"]["front"]["cells"][position] = cell
    rig_copy.write_text(yaml.safe_dump(data))
    assert main(["check", str(rig_copy)]) == 2
    err = capsys.readouterr().err
    assert f"loadcells.front.cells.{position}" in err and len(err.splitlines()) == 1


def test_bus_and_channel_names_are_refused(rig_copy: Path) -> None:
    data = yaml.safe_load(rig_copy.read_text())
    data["can"]["buses"]["../bus"] = data["can"]["buses"].pop("rig")
    rig_copy.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"can\.buses\.\.\./bus.*bus name"):
        load_rig(rig_copy)
    data = yaml.safe_load((ROOT / "rigs" / "multileaf-spring-only.yaml").read_text())
    data.pop("simulation")
    data["can"]["channels"]["a/b"] = data["can"]["channels"].pop("L1")
    rig_copy.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="channel name"):
        load_rig(rig_copy)


def test_errors_never_print_a_whole_file(tmp_path: Path) -> None:
    from rigdaq.config.truth import load_truth

    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash " * 200)
    with pytest.raises(ConfigError) as exc:
        load_truth(secret)
    assert len(str(exc.value)) < 300 and "characters)" in str(exc.value)


def test_truth_file_named_by_a_recording_stays_beside_its_rig(tmp_path: Path) -> None:
    from rigdaq.report.run_data import _truth_file

    (tmp_path / "rigs" / "sim").mkdir(parents=True)
    (tmp_path / "rigs" / "sim" / "x.sim.yaml").write_text("x: 1")
    (tmp_path / "secret.yaml").write_text("x: 1")
    rig = str(tmp_path / "rigs" / "rig.yaml")

    def meta(sim: object) -> Meta:
        return {"rig": {"path": rig, "yaml": yaml.safe_dump({"simulation": sim})}}

    assert _truth_file(meta("sim/x.sim.yaml")) == tmp_path / "rigs" / "sim" / "x.sim.yaml"
    assert _truth_file(meta("../secret.yaml")) is None
    assert _truth_file(meta(str(tmp_path / "secret.yaml"))) is None
    assert _truth_file(meta(["not", "a", "path"])) is None


def test_a_fifo_or_device_as_run_mcap_is_refused_without_blocking(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo, dev = tmp_path / "fifo-run", tmp_path / "dev-run"
    fifo.mkdir()
    dev.mkdir()
    os.mkfifo(fifo / "run.mcap")
    (dev / "run.mcap.partial").symlink_to("/dev/zero")
    for run in (fifo, dev):
        for command in ("info", "process", "recover"):
            assert main([command, str(run)]) == 2
            assert "not a regular file" in capsys.readouterr().err
