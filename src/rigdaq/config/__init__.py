"""Configuration files: rigs, calibrations, sequences, signal library (YAML, validated, frozen)."""

from rigdaq.config.calibration import CellCalibration, load_calibration, load_calibration_dir
from rigdaq.config.can import BusConfig, CanConfig, ChannelSource, SetpointConfig
from rigdaq.config.rig import HANGER_POSITIONS, Rig, load_rig

__all__ = [
    "HANGER_POSITIONS",
    "BusConfig",
    "CanConfig",
    "CellCalibration",
    "ChannelSource",
    "Rig",
    "SetpointConfig",
    "load_calibration",
    "load_calibration_dir",
    "load_rig",
]
