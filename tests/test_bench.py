"""The plain SB3 script the overhead benchmark compares against must use the study files' hyperparameters."""
import pytest
from stable_baselines3.common.utils import LinearSchedule

from harness.experiment import build_experiment
from harness.perf.plain_sb3 import CONFIGS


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


def test_bench_md_replaces_the_sections_measured_and_keeps_the_others():
    from harness.bench import merge_sections

    first = merge_sections("", ["# Performance figures"], {"overhead": ["", "ratio 0.99"], "storage": ["", "5 ms"]})
    second = merge_sections(first, ["# Performance figures"], {"storage": ["", "6 ms"], "solve": ["", "8.1 s"]})
    lines = second.splitlines()
    assert lines[0] == "# Performance figures" and "ratio 0.99" in lines and "6 ms" in lines and "8.1 s" in lines
    assert "5 ms" not in lines
    assert [x for x in lines if x.startswith("<!--")] == [
        "<!-- section overhead -->", "<!-- section storage -->", "<!-- section solve -->"]
