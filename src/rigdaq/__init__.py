"""rigdaq: data acquisition, drive and post-processing for leaf-spring suspension rigs."""

from rigdaq.errors import (
    BusError,
    CalibrationError,
    ConfigError,
    GeometryError,
    LimitError,
    RecordingError,
    RigdaqError,
    SignalError,
)

__version__ = "0.1.0"

__all__ = [
    "BusError",
    "CalibrationError",
    "ConfigError",
    "GeometryError",
    "LimitError",
    "RecordingError",
    "RigdaqError",
    "SignalError",
    "__version__",
]
