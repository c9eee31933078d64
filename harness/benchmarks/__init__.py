"""Benchmark suites run: every (experiment, seed) of a suite through the training pool on this machine or on a
Dask cluster (harness.cluster), and the suite's record. Above both rooms, so neither imports the other."""
