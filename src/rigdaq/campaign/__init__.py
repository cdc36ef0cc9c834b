"""Campaigns: one Dask task per run (reprocess with a new calibration, refit with a model), on
a LocalCluster (all cores) or a lab's scheduler; results into each run and the catalog.

Nothing heavy is imported here: :mod:`rigdaq.campaign.cluster` imports ``distributed``.
"""
