"""Experiment definitions, defaults, the batch kernels' drivers and the command line."""
