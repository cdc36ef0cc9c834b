"""Where the field files are: real logs and EDS/DCF files of other projects, which the tests
read but the project never commits (``shared/data/field/`` beside the checkout, as a session's
and CI's clones have it, or ``$RIGDAQ_FIELD_DATA``). Tests skip where the folder is absent."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def field_dir(kind: str) -> Path:
    """``kind`` (``logs`` or ``eds``) of the field data: ``$RIGDAQ_FIELD_DATA/kind``, else the
    first ``shared/data/field/kind`` beside the checkout or above it (a worktree)."""
    given = os.environ.get("RIGDAQ_FIELD_DATA")
    candidates = [Path(given)] if given else []
    candidates += [p / "shared" / "data" / "field" for p in (ROOT.parent, ROOT.parents[1])]
    return next((p / kind for p in candidates if (p / kind).is_dir()), candidates[-1] / kind)


FIELD_LOGS = field_dir("logs")
FIELD_EDS = field_dir("eds")
