"""Characterisation of a spring: the thesis's test programme, recorded resumably, its models
fitted on some runs and cross-validated on the rest, and its report (docs/characterise.md).

:mod:`~rigdaq.characterise.programme` reads programme files, :mod:`~rigdaq.characterise.runs`
records a programme's runs and keeps their manifest, :mod:`~rigdaq.characterise.cross_validation`
fits and scores the models per hanger position, :mod:`~rigdaq.characterise.report` writes the
report (with the plots and tables of :mod:`rigdaq.report`, the package below).
"""
