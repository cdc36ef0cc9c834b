"""Post-processing: EPLS models and fitting, loaded length, beams, hangers, metrics, NN."""
