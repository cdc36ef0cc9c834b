"""Configuration files: rigs, calibrations, sequences, signal library."""
