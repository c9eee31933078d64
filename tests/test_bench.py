"""The plain SB3 script the overhead benchmark compares against must use the study files' hyperparameters."""
import pytest
from stable_baselines3.common.utils import LinearSchedule

from harness.config import build_experiment
from harness.plain_sb3 import CONFIGS


def _plain(v):
    if isinstance(v, LinearSchedule):
        return ("linear", v.start, v.end, v.end_fraction)
    return v


@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_plain_script_matches_study(algo):
    exp = build_experiment(f"cartpole_{algo}")
    cls, n_envs, steps, hp = CONFIGS[algo]
    assert cls is exp.algo_spec().cls and n_envs == exp.n_envs and steps == exp.total_timesteps
    ours = {k: _plain(v) for k, v in exp.sb3_hyperparams().items()}
    assert ours == {k: _plain(v) for k, v in hp.items()}
