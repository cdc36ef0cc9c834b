"""Plots, tables and the reports of one run: run report, fit, model comparison, calibration.

The characterisation of a spring over a programme of runs is :mod:`rigdaq.characterise`, the
package above, which builds its report from these plots and tables.
"""
