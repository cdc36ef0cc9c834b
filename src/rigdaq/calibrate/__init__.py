"""Calibration of uni-axial cells (shakedown, modulus fit, records) and of whole 6clcs.

Kat (2012), App. A.1 and A.2; ``rigdaq calibrate`` is the command layer over
:func:`rigdaq.calibrate.procedure.calibrate_cell` and :mod:`rigdaq.calibrate.sixclc`.
"""
