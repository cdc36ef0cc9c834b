"""The one exception hierarchy of rigdaq, rooted at RigdaqError."""

MAX_SHOWN = 80
"""Characters of a value an error message shows: a file's whole contents never reach the line."""


def shown(value: object, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` cut to ``limit`` characters (with the full length) for one-line errors."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[: limit - 3]}... ({len(text)} characters)"


class RigdaqError(Exception):
    """Base of every error rigdaq raises on purpose; the CLI prints its message and exits 2."""


class ConfigError(RigdaqError, ValueError):
    """A configuration file is missing, malformed or inconsistent.

    The message names the file, the key path, the value found and what was expected.
    """

    def __init__(
        self, file: object, key: str, value: object, expected: str, *, limit: int = MAX_SHOWN
    ) -> None:
        """``limit``: characters of ``value`` shown (raise it for a library's one-line
        explanation, which must reach the line whole; file contents keep the default)."""
        self.file = str(file)
        self.key = key
        self.value = value
        self.expected = expected
        where = f"{self.file}: {key}" if key else self.file
        super().__init__(f"{where}: got {shown(value, limit)}, expected {expected}")


class GeometryError(RigdaqError, ValueError):
    """A six-component load-cell geometry is singular or badly conditioned."""


class CalibrationError(RigdaqError, ValueError):
    """A calibration cannot be fitted or is implausible."""


class SignalError(RigdaqError, ValueError):
    """A signal is undefined or violates the rig's limits."""


class LimitError(RigdaqError):
    """A live limit was breached and the run was stopped."""


class BusError(RigdaqError):
    """The CAN bus cannot be opened, went bus-off or lost frames beyond recovery."""


class RecordingError(RigdaqError):
    """A recording cannot be written, read or recovered."""


class CatalogError(RigdaqError):
    """The run catalog cannot be opened, read or written, or a selection is malformed."""


class CampaignError(RigdaqError):
    """A campaign cannot start (no scheduler, empty selection) or some of its runs failed."""
