"""Bounded reads of regular files: the bytes, or a ConfigError naming the file.

The lowest layer of file input (under :mod:`rigdaq.canmodel` and :mod:`rigdaq.config`), so a
DBC, an EDS and a YAML file are all refused the same way.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from rigdaq.errors import ConfigError

MAX_FILE_BYTES = 1 << 20
"""Largest configuration file read (YAML, DBC or EDS); the shipped ones are under 20 kB."""


def read_bytes(path: Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (ConfigError otherwise).

    A FIFO, a device or a symlink to one is refused before it is opened, so nothing blocks or
    reads without end.
    """
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise ConfigError(path, "", "not a regular file", "a regular file")
        if st.st_size > limit:
            raise ConfigError(path, "", f"{st.st_size} bytes", f"a file of at most {limit} bytes")
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(path, "", "missing file", "an existing file") from None
    except OSError as exc:
        raise ConfigError(path, "", exc.strerror, "a readable file") from None
    if len(data) > limit:
        raise ConfigError(path, "", f"over {limit} bytes", f"a file of at most {limit} bytes")
    return data
