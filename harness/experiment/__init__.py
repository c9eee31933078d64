"""The experiment room: what a run is. The Experiment, experiment files (`studies/*.toml`), overrides, validation,
hyperparameter coercion against SB3's signatures, the algorithm table, envs, suites and the seed policy.

Importing this package is cheap (no SB3, no torch): the modules that need them import them when used.
"""
from harness.experiment.experiment import Experiment
from harness.experiment.files import experiment_names, load_experiment_file, own_config_id
from harness.experiment.overrides import build_experiment

__all__ = ["Experiment", "build_experiment", "experiment_names", "load_experiment_file", "own_config_id"]
