"""Fixtures for the ``socketcan`` tests: a real SocketCAN ``vcan0`` and python-can buses on it.

Every test in this folder is marked ``socketcan`` automatically. These tests need a kernel with
AF_CAN and ``vcan0`` up; on a host without one run them through the throwaway VM::

    scripts/vcan-run .venv/bin/python -m pytest -m socketcan tests/socketcan -p no:cacheprovider

A missing ``vcan0`` (or missing can-utils) fails the tests, it never skips them: a skipped
socketcan suite has not been passed.
"""

from __future__ import annotations

import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

HERE = Path(__file__).resolve().parent
CHANNEL = "vcan0"
ARPHRD_CAN = 280  # /sys/class/net/<if>/type of a CAN interface (linux/if_arp.h)
HOW_TO_RUN = (
    "run the socketcan tests where vcan0 is up, e.g. through the VM: "
    "scripts/vcan-run .venv/bin/python -m pytest -m socketcan tests/socketcan"
)


def pytest_addoption(parser: pytest.Parser, pluginmanager: pytest.PytestPluginManager) -> None:
    """Accept ``-o cache_dir=...`` even when the cache plugin is disabled.

    scripts/test runs this folder with ``-p no:cacheprovider -o cache_dir=...``; without the
    plugin ``cache_dir`` is an unknown ini key, whose warning ``filterwarnings = error`` would
    turn into an error before any test runs.
    """
    if pluginmanager.is_blocked("cacheprovider"):
        parser.addini("cache_dir", "unused here: the cache plugin is disabled")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test collected from this folder ``socketcan`` (before ``-m`` selects).

    The hook sees the whole session's items, so only those under this folder are marked.
    """
    for item in items:
        if HERE in Path(item.path).resolve().parents:
            item.add_marker(pytest.mark.socketcan)


def _interface_problem(name: str) -> str | None:
    """Why ``name`` is not a usable SocketCAN interface, or None when it is."""
    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    sys_dir = Path("/sys/class/net") / name
    if not sys_dir.is_dir():
        return f"network interface {name} does not exist"
    if int((sys_dir / "type").read_text().strip()) != ARPHRD_CAN:
        return f"{name} is not a CAN interface"
    if not int((sys_dir / "flags").read_text().strip(), 16) & 0x1:  # IFF_UP
        return f"{name} is down"
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((name,))
    except OSError as exc:
        return f"cannot bind a CAN_RAW socket to {name}: {exc}"
    return None


@pytest.fixture(scope="session")
def vcan_channel() -> str:
    """The SocketCAN channel of the tests, ``"vcan0"``, after checking that it is up.

    Fails (never skips) when it is not.
    """
    problem = _interface_problem(CHANNEL)
    if problem is not None:
        pytest.fail(f"no usable SocketCAN {CHANNEL}: {problem}; {HOW_TO_RUN}", pytrace=False)
    return CHANNEL


@pytest.fixture
def vcan_bus(vcan_channel: str) -> Iterator[can.BusABC]:
    """An open python-can ``socketcan`` bus on vcan0 (defaults otherwise), shut down afterwards."""
    bus = can.Bus(interface="socketcan", channel=vcan_channel)
    try:
        yield bus
    finally:
        bus.shutdown()


@pytest.fixture(scope="session")
def can_utils() -> dict[str, str]:
    """Paths of the can-utils programs the interop tests run; fails when one is missing."""
    found = {name: shutil.which(name) for name in ("candump", "cansend", "cangen")}
    missing = sorted(name for name, path in found.items() if path is None)
    if missing:
        pytest.fail(
            f"can-utils programs not found: {', '.join(missing)} (Debian package can-utils; "
            "scripts/vcan/setup installs it)",
            pytrace=False,
        )
    return {name: path for name, path in found.items() if path is not None}
