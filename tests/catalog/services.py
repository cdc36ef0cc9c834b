"""Real services for the catalog and campaign tests: a PostgreSQL server on a temporary data
directory and a free port (as the ``postgres`` user when the suite runs as root: postgres
refuses root), and a ``dask scheduler`` with ``dask worker`` processes.

Debian's ``postgresql`` package is installed by ``scripts/_debian``; a missing server fails
these tests (it does not skip them).
"""

from __future__ import annotations

import contextlib
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import psycopg
import pytest


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _pg_bin() -> Path:
    found = sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))
    if found:
        return found[-1].parent
    initdb = shutil.which("initdb")
    if initdb:
        return Path(initdb).resolve().parent
    pytest.fail("PostgreSQL is not installed: run scripts/_debian (Debian package postgresql)")


def _as_user(cmd: list[str]) -> list[str]:
    """Run as ``postgres`` when we are root (initdb and postgres refuse root)."""
    if os.geteuid() != 0:
        return cmd
    return ["runuser", "-u", "postgres", "--", *cmd]


@contextlib.contextmanager
def postgres_server() -> Iterator[str]:
    """A started PostgreSQL server; yields its admin URL (trust auth on 127.0.0.1)."""
    bindir = _pg_bin()
    base = Path(tempfile.mkdtemp(prefix="rigdaq-pg-"))
    data, sock = base / "data", base / "sock"
    sock.mkdir()
    if os.geteuid() == 0:
        pw = pwd.getpwnam("postgres")
        for p in (base, sock):
            os.chown(p, pw.pw_uid, pw.pw_gid)
    port = free_port()
    run = {"check": True, "capture_output": True, "text": True}
    subprocess.run(
        _as_user([str(bindir / "initdb"), "-D", str(data), "-A", "trust", "-U", "rigdaq"]), **run
    )
    opts = f"-p {port} -k {sock} -c listen_addresses=127.0.0.1 -c fsync=off"
    ctl = [str(bindir / "pg_ctl"), "-D", str(data), "-l", str(base / "log"), "-w"]
    subprocess.run(_as_user([*ctl, "-o", opts, "start"]), **run)
    try:
        yield f"postgresql://rigdaq@127.0.0.1:{port}/postgres"
    finally:
        stop = _as_user([*ctl, "-m", "immediate", "stop"])
        subprocess.run(stop, check=False, capture_output=True)
        shutil.rmtree(base, ignore_errors=True)


def new_database(admin_url: str) -> str:
    """A new, empty database on the server; its URL."""
    name = f"t_{uuid.uuid4().hex[:12]}"
    with psycopg.connect(admin_url, autocommit=True) as conn:
        conn.execute(f"CREATE DATABASE {name}")
    return admin_url.rsplit("/", 1)[0] + f"/{name}"


def _dask(*args: str) -> list[str]:
    return [sys.executable, "-m", "dask", *args]


def _wait_port(port: int, proc: subprocess.Popen[bytes], timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"dask exited with {proc.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"nothing listens on port {port} after {timeout} s")


class DaskProcesses:
    """A ``dask scheduler`` and ``dask worker`` processes (no nanny: a kill is a real death)."""

    def __init__(self, workers: int, log_dir: Path) -> None:
        port = free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen[bytes]] = []
        self.logs: list[BinaryIO] = []
        self.scheduler = self._start(
            "scheduler",
            ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
        )
        _wait_port(port, self.scheduler)
        self.workers = [
            self._start(
                f"worker{i}",
                [
                    "worker",
                    self.address,
                    "--name",
                    f"w{i}",
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--local-directory",
                    str(log_dir / f"w{i}"),
                ],
            )
            for i in range(workers)
        ]
        self._wait_workers(workers)

    def _start(self, name: str, args: list[str]) -> subprocess.Popen[bytes]:
        log = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 (closed in close())
        self.logs.append(log)
        proc = subprocess.Popen(_dask(*args), stdout=log, stderr=subprocess.STDOUT)
        self.procs.append(proc)
        return proc

    def _wait_workers(self, n: int, timeout: float = 90.0) -> None:
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=timeout)

    def kill_busy_worker(self, prefix: str, timeout: float = 60.0) -> tuple[int, list[str]]:
        """SIGKILL the first worker seen processing a task whose key starts with ``prefix``;
        returns its index and the keys it held."""
        from distributed import Client

        end = time.monotonic() + timeout
        with Client(self.address, timeout="30s") as c:
            while time.monotonic() < end:
                for addr, keys in c.processing().items():
                    held = [str(k) for k in keys if str(k).startswith(prefix)]
                    if held:
                        i = int(c.scheduler_info()["workers"][addr]["name"][1:])
                        self.workers[i].send_signal(signal.SIGKILL)
                        self.workers[i].wait()
                        return i, held
                time.sleep(0.01)
        raise TimeoutError(f"no worker processed a {prefix}* task within {timeout} s")

    def close(self) -> None:
        """Stop every process (those still running)."""
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for log in self.logs:
            log.close()
