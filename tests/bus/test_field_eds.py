"""EDS/DCF files from the field, and crafted ones, through ``rigdaq check`` (issue 19, E-G).

Each field file (``$RIGDAQ_FIELD_DATA/eds``, else shared/data/field/eds beside the checkout; skipped
where absent, never copied into the project) and its cut and byte-inverted copies is checked
as a CANopen node of the spring-only rig: it loads, or is refused in one line with exit 2,
never a traceback. The crafted files are rigs/amp404.eds edited in a test folder.
"""

from __future__ import annotations

import logging
import os
import random
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from rigdaq import cli
from rigdaq.canmodel.eds import eds_text
from rigdaq.canmodel.pdo import pdo_messages, read_eds
from rigdaq.config import load_rig
from rigdaq.errors import ConfigError

from ..canopen_rig import rig_text, write_rig
from ..field_data import FIELD_EDS

ROOT = Path(__file__).resolve().parents[2]
EDS = ROOT / "rigs" / "amp404.eds"
FIELD = FIELD_EDS
FIELD_FILES = sorted(FIELD.glob("*.[ed][dc][sf]")) if FIELD.is_dir() else []
#: each field file as given, cut at a quarter, half and three quarters, with 64 bytes
#: inverted at a quarter, half and three quarters, and with 3 bytes at random places (seeds 1-3)
#: made characters that mean something to an INI reader or a number (a copy each)
DAMAGE = (
    *("whole", "cut 1/4", "cut 1/2", "cut 3/4", "inverted 1/4", "inverted 1/2", "inverted 3/4"),
    *("syntax 1", "syntax 2", "syntax 3"),
)


def damaged(src: Path, how: str, folder: Path) -> Path:
    """A copy of ``src`` in ``folder`` damaged as ``how`` (one of :data:`DAMAGE`) says."""
    data = bytearray(src.read_bytes())
    if how != "whole":
        kind, frac = how.split()
        if kind == "syntax":
            rng = random.Random(f"{src.name} {frac}")
            for at in rng.sample(range(len(data)), 3):
                data[at] = rng.choice(b"0123456789abcdefxX=[];\n\xb5 $+")
        elif kind == "cut":
            data = data[: len(data) * int(frac[0]) // int(frac[2])]
        else:
            at = len(data) * int(frac[0]) // int(frac[2])
            data[at : at + 64] = bytes(b ^ 0xFF for b in data[at : at + 64])
    out = folder / src.name
    out.write_bytes(bytes(data))
    return out


def field_rig(eds: Path, folder: Path, node_id: int = 5) -> Path:
    """rigs/multileaf-spring-only.yaml with ``eds`` as CANopen node FIELD of its bus (no
    channel reads it: the file is read, its TPDOs made messages of the bus's decoder)."""
    text = (ROOT / "rigs" / "multileaf-spring-only.yaml").read_text()
    for old, new in {
        "simulation: sim/": f"simulation: {ROOT}/rigs/sim/",
        "calibration_dir: ../calibration": f"calibration_dir: {ROOT}/calibration",
        "dbc: rigdaq.dbc}": f"dbc: {ROOT}/rigs/rigdaq.dbc, canopen: {{nodes: "
        f"{{FIELD: {{id: {node_id}, eds: '{eds}'}}}}}}}}",
    }.items():
        assert old in text, old
        text = text.replace(old, new)
    rig = folder / "rig.yaml"
    rig.write_text(text)
    return rig


def check(rig: Path, capsys: pytest.CaptureFixture[str], *debug: str) -> tuple[int, str, str]:
    """``rigdaq check RIG`` in this process: exit status, stdout, stderr."""
    rc = cli.main([*debug, "check", str(rig)])
    out, err = capsys.readouterr()
    return rc, out, err


def edited(folder: Path, name: str = "amp404.eds", **replace: str) -> Path:
    """rigs/amp404.eds with each ``old -> new`` of ``replace`` (each must occur)."""
    text = EDS.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    out = folder / name
    out.write_text(text, encoding="utf-8")
    return out


@pytest.mark.skipif(not FIELD_FILES, reason=f"no field EDS files in {FIELD}")
@pytest.mark.parametrize("how", DAMAGE)
@pytest.mark.parametrize("src", FIELD_FILES, ids=lambda p: p.name)
def test_each_field_eds_loads_or_is_refused_in_one_line(tmp_path, capsys, src, how) -> None:
    eds = damaged(src, how, tmp_path)
    rc, out, err = check(field_rig(eds, tmp_path), capsys)  # an escaping exception fails here
    if rc == 0:
        assert err == "" and out.splitlines()[-1] == "ok", err
        assert f"CANopen node FIELD: id 5, EDS {eds.name}" in out
    else:
        assert rc == 2, err
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("rigdaq check: error: "), err
        assert eds.name in lines[0], lines[0]


FIELD_REFUSALS = {
    # what canopen alone said: "No option 'Line5' in section: 'Comments'"
    "canopennode_IO.eds": "[Comments] Line5: got 'missing (the file has line5)', expected "
    "Line1..Line5 as its Lines=5 says",
    # canopen: "invalid literal for int() with base 0: ''"
    "canopennode_DS301_profile.eds": "[DeviceInfo] VendorNumber: got '', expected an integer",
    # canopen: "unsupported operand type(s) for +: 'NoneType' and 'int'"
    "roscanopen_proxy_slave.eds": "[1A00sub0]: got 'no integer DefaultValue or ParameterValue', "
    "expected the number of objects TPDO1 maps: a [1A00sub0] section with its DefaultValue "
    "(canopen reads no CompactSubObj values)",
    # canopen logged "0x6041 was not found in Object Dictionary" and mapped nothing
    "canopen_sample.eds": "[1A00sub1]: got '0x60410010, object 0x6041sub0', expected an object "
    "the file describes, mapped by enabled TPDO1",
}


@pytest.mark.parametrize("name", sorted(FIELD_REFUSALS))
def test_a_field_eds_refusal_says_which_section_and_key_rigdaq_expected(
    tmp_path, capsys, name
) -> None:
    if not (FIELD / name).is_file():
        pytest.skip(f"{FIELD / name} absent")
    rc, _, err = check(field_rig(FIELD / name, tmp_path), capsys)
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith(f"rigdaq check: error: {FIELD / name}: {FIELD_REFUSALS[name]}"), err


def test_canopennode_demo_device_with_its_inputs_all_named_input_loads() -> None:
    src = FIELD / "canopendemo_demoDevice.eds"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    tpdos = read_eds(src, 5)[0]
    assert [e.name for e in tpdos[0].entries] == ["Input_6000sub1", "Input_6000sub2"]
    assert len(pdo_messages("FIELD", tpdos)) == 2  # cantools: "Input and Input overlapping"


# --- E: mapped objects of one name -------------------------------------------------------


def alike(folder: Path) -> Path:
    """amp404.eds with its six inputs all named ``AI Input PV`` (as CiA 401 arrays do)."""
    return edited(
        folder,
        **{f"ParameterName=AI Input PV {i}\n": "ParameterName=AI Input PV\n" for i in range(1, 7)},
    )


def test_objects_of_one_name_are_named_by_index_and_subindex(tmp_path) -> None:
    tpdos = read_eds(alike(tmp_path), 1)[0]
    names = [e.name for t in tpdos for e in t.entries]
    assert names == [f"AI_Input_PV_9130sub{i}" for i in range(1, 7)]
    # a frame of TPDO1 decodes each input under its own name
    import cantools

    msg = pdo_messages("AMP1", tpdos)[0]
    db = cantools.database.can.Database(messages=[msg])
    db.refresh()
    frame = (1234).to_bytes(4, "little", signed=True) + (-5).to_bytes(4, "little", signed=True)
    got = db.decode_message(msg.frame_id, frame)
    assert got == pytest.approx({"AI_Input_PV_9130sub1": 1234e-6, "AI_Input_PV_9130sub2": -5e-6})


def test_unique_names_are_kept_so_existing_channel_maps_still_work() -> None:
    names = [e.name for t in read_eds(EDS, 1)[0] for e in t.entries]
    assert names == [f"AI_Input_PV_{i}" for i in range(1, 7)]
    load_rig(ROOT / "rigs" / "amp-canopen.yaml")


def test_a_rig_reads_objects_of_one_name_by_their_index_and_subindex(tmp_path, capsys) -> None:

    eds = alike(tmp_path)
    text = rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"})
    for i in range(1, 7):
        text = text.replace(f"signal: AI_Input_PV_{i}}}", f"signal: AI_Input_PV_9130sub{i}}}")
    (tmp_path / "rig.yaml").write_text(text)
    rc, out, err = check(tmp_path / "rig.yaml", capsys)
    assert (rc, err) == (0, "") and "[0x9130sub1:32, 0x9130sub2:32]" in out
    # and the old names are refused naming the EDS and the names it has
    (tmp_path / "old.yaml").write_text(rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"}))
    rc, _, err = check(tmp_path / "old.yaml", capsys)
    assert rc == 2 and f"node AMP1 in {eds} (AI_Input_PV_9130sub1," in err, err


# --- F: the encoding ----------------------------------------------------------------------

MICRO = "; input range 0..2 mV/V, resolution 1 µV/V\n[FileInfo]"


@pytest.mark.parametrize("encoding, said", [("latin-1", "cp1252"), ("utf-8", "utf-8")])
def test_an_eds_in_latin1_or_utf8_is_read_once_on_a_utf8_locale(tmp_path, encoding, said) -> None:
    eds = tmp_path / "amp404.eds"
    eds.write_bytes(EDS.read_text().replace("[FileInfo]", MICRO, 1).encode(encoding))
    assert eds_text(eds) == (eds.read_bytes().decode(encoding), said)

    (tmp_path / "rig.yaml").write_text(rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"}))
    env = {**os.environ, "LC_ALL": "C.UTF-8", "LANG": "C.UTF-8", "PYTHONUTF8": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "rigdaq", "check", str(tmp_path / "rig.yaml")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert (proc.returncode, proc.stderr) == (0, ""), proc.stderr
    note = "EDS amp404.eds (read as cp1252, not UTF-8), mapping read"
    assert (note in proc.stdout) == (encoding == "latin-1"), proc.stdout


# --- G: one line before a refusal, the libraries' lines with --debug ----------------------


def logging_and_refused(folder: Path) -> Path:
    """amp404.eds with an object of a data type canopen logs it does not know, and TPDO1
    mapping an object the file lacks (canopen logs that too, and leaves it out)."""
    return edited(
        folder,
        **{
            "[9130]\n": "[2000]\nParameterName=Vendor thing\nObjectType=0x7\nDataType=0x0040\n"
            "AccessType=ro\n\n[9130]\n",
            "DefaultValue=0x91300120": "DefaultValue=0x91400120",
        },
    )


def test_a_refused_eds_is_one_stderr_line_and_more_with_debug(tmp_path) -> None:
    rig = field_rig(logging_and_refused(tmp_path), tmp_path, node_id=1)
    runs = [
        subprocess.run(
            [sys.executable, "-m", "rigdaq", *debug, "check", str(rig)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        for debug in ([], ["--debug"])
    ]
    plain, debug = (p.stderr.splitlines() for p in runs)
    assert runs[0].returncode == 2 and len(plain) == 1, plain
    assert plain[0].endswith(
        "amp404.eds: [1A00sub1]: got '0x91400120, object 0x9140sub1', expected an object the "
        "file describes, mapped by enabled TPDO1"
    ), plain
    assert any("canopen" in line and "0x40" in line for line in debug), debug
    assert any(line.startswith("rigdaq.errors.ConfigError: ") for line in debug), debug


def test_field_sample_eds_is_one_line_of_stderr(tmp_path) -> None:
    src = FIELD / "canopen_sample.eds"
    if not src.is_file():
        pytest.skip(f"{src} absent")
    proc = subprocess.run(
        [sys.executable, "-m", "rigdaq", "check", str(field_rig(src, tmp_path))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr


def test_fit_of_an_empty_import_is_one_line_without_numpys_warnings(tmp_path) -> None:
    log = tmp_path / "empty.log"  # two frames of no rig message: a run of no samples
    log.write_text("(1.000000) vcan0 123#00\n(1.001000) vcan0 124#00\n")
    rigdaq = [sys.executable, "-m", "rigdaq"]
    rig = ROOT / "rigs" / "multileaf-spring-only.yaml"
    out = tmp_path / "rec"
    subprocess.run(
        [*rigdaq, "import", str(log), "--rig", str(rig), "--out", str(out)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    (run,) = out.iterdir()
    proc = subprocess.run(
        [*rigdaq, "fit", str(run), "--out", str(tmp_path / "fit")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "no samples to fit" in proc.stderr and "RuntimeWarning" not in proc.stderr


def test_libraries_lines_and_warnings_show_only_with_debug_rigdaqs_own_always(capsys) -> None:
    own = compile("import warnings; warnings.warn('rigdaq says')", "rigdaq/x.py", "exec")
    loggers = [logging.getLogger(name) for name in cli.LIBRARY_LOGGERS]
    before = [(log.handlers[:], log.propagate, log.level) for log in loggers]
    for debug in (False, True):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with cli.quiet_libraries(debug):
                logging.getLogger("canopen.objectdictionary").warning("canopen says")
                logging.getLogger("cantools.database").warning("cantools says")
                np.mean(np.array([]))  # RuntimeWarning: Mean of empty slice
                warnings.warn("a library says", DeprecationWarning, stacklevel=1)
                exec(own, {"__name__": "rigdaq.x"})
        said = capsys.readouterr().err + "".join(str(w.message) for w in seen)
        assert "rigdaq says" in said
        for what in ("canopen says", "cantools says", "Mean of empty slice", "a library says"):
            assert (what in said) == debug, (what, said)
    assert [(log.handlers, log.propagate, log.level) for log in loggers] == before


# --- EDS notes: the refusals name the EDS -------------------------------------------------


def test_two_nodes_of_one_cob_id_are_refused_naming_the_eds(tmp_path, capsys) -> None:

    fixed = edited(tmp_path, "fixed.eds", **{"DefaultValue=$NODEID+0x180": "DefaultValue=0x1A0"})
    (tmp_path / "rig.yaml").write_text(
        rig_text(**{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {fixed}"})
    )
    rc, _, err = check(tmp_path / "rig.yaml", capsys)
    assert rc == 2 and err == (
        f"rigdaq check: error: {fixed}: node AMP2: got 'AMP2_TPDO1 COB-ID 0x1A0', expected a "
        "COB-ID no other message of bus rig has (AMP1_TPDO1 has it)\n"
    )


@pytest.mark.parametrize(
    "replace, key, expected",
    [
        (
            {"[FileInfo]": "[Comments]\nLines=2\nLine1=x\nline2=y\n\n[FileInfo]"},
            "[Comments] Line2",
            "Line1..Line2",
        ),
        ({"DataType=0x0004": "DataType=0004"}, "DataType", "an integer"),
        ({"[9130sub6]": "[9131sub6]"}, "[9131sub6]: got '[9131] not given before it'", "given"),
        ({"AI Input PV\nObjectType=0x8": "AI Input PV\nObjectType=0x6"}, "ObjectType=0x6", "0x9"),
        ({"Dummy0001=0": "Dummy0001=0x0"}, "[DummyUsage] Dummy0001", "a decimal integer"),
        ({"[1000]": "[1000]\n[1000]"}, "line", "each section, and each key of a section, once"),
        ({"DefaultValue=0x91300120": "DefaultValue=0x91300140"}, "[1A00]", "at most 64 bits"),
        ({"DefaultValue=0x91300220": "DefaultValue=0x91300120"}, "[1A00sub2]", "each object once"),
    ],
)
def test_an_eds_refusal_names_the_file_section_and_key(tmp_path, replace, key, expected) -> None:
    eds = edited(tmp_path, **replace)
    with pytest.raises(ConfigError) as err:
        read_eds(eds, 1)
    text = str(err.value)
    assert text.startswith(f"{eds}: ") and key in text and expected in text, text
    assert "\n" not in text


def test_a_run_records_the_latin1_eds_it_loaded_and_rebuilds_the_rig_from_it(tmp_path) -> None:
    from rigdaq.record.metadata import rebuild_rig, run_metadata

    eds = tmp_path / "amp404.eds"
    eds.write_bytes(EDS.read_text().replace("[FileInfo]", MICRO, 1).encode("latin-1"))
    rig = write_rig(tmp_path, **{f"eds: {ROOT}/rigs/amp404.eds": f"eds: {eds}"})
    meta = run_metadata(rig)
    assert "1 µV/V" in meta["eds/rig/AMP1"]["text"]
    (tmp_path / "rebuilt").mkdir()
    again = rebuild_rig(meta, tmp_path / "rebuilt")
    nodes = {n.name: n for n in again.can.bus("rig").canopen}
    assert nodes["AMP1"].tpdos == rig.can.bus("rig").canopen[0].tpdos
    assert nodes["AMP1"].eds_encoding == "utf-8"  # the recording holds the text, as UTF-8
