"""Recording: lossless MCAP of every frame, derived HDF5 run files, recovery, run directories."""

from rigdaq.canmodel.frames import Frames
from rigdaq.record.hdf5 import RunFile
from rigdaq.record.live import LiveRecording
from rigdaq.record.mcap_reader import McapRunReader, read_events, read_metadata
from rigdaq.record.mcap_writer import FrameRecorder, RecorderStats
from rigdaq.record.metadata import run_metadata
from rigdaq.record.process import Conversion, process_run
from rigdaq.record.recover import RecoveryReport, recover_mcap, recover_run
from rigdaq.record.run import RunDir, RunInfo, finish_file, list_runs, new_run, open_run, run_info

__all__ = [
    "Conversion",
    "FrameRecorder",
    "Frames",
    "LiveRecording",
    "McapRunReader",
    "RecorderStats",
    "RecoveryReport",
    "RunDir",
    "RunFile",
    "RunInfo",
    "finish_file",
    "list_runs",
    "new_run",
    "open_run",
    "process_run",
    "read_events",
    "read_metadata",
    "recover_mcap",
    "recover_run",
    "run_info",
    "run_metadata",
]
