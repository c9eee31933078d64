"""The training room: `run(experiment, seed)`, the one pool that runs many of them, the SB3 callbacks they train
with, run folders (written atomically, read back by the reports), provenance, progress and exact scores.

Importing the package is cheap; `harness.training.run` and `harness.training.pool` import SB3 and torch.
"""
