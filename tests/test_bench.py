"""The plain SB3 script the overhead benchmark compares against must use the study files' hyperparameters."""
import pytest
from stable_baselines3.common.utils import LinearSchedule

from harness.experiment import build_experiment
from harness.experiment.hyperparams import sb3_hyperparams
from harness.perf.plain_sb3 import CONFIGS


def _plain(v):
    if isinstance(v, LinearSchedule):
        return ("linear", v.start, v.end, v.end_fraction)
    if hasattr(v, "initial_value"):  # x * progress_remaining: the harness's LinearToZero and the script's own
        return ("linear_to_zero", v.initial_value)
    return v


@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_plain_script_matches_study(algo):
    exp = build_experiment(f"cartpole_{algo}")
    cls, n_envs, steps, hp = CONFIGS[algo]
    assert cls is exp.algo_spec().cls and n_envs == exp.n_envs and steps == exp.total_timesteps
    ours = {k: _plain(v) for k, v in sb3_hyperparams(exp).items()}
    assert ours == {k: _plain(v) for k, v in hp.items()}


def test_bench_md_replaces_the_sections_measured_and_keeps_the_others():
    from harness.perf.command import merge_sections

    first = merge_sections("", ["# Performance figures"], {"overhead": ["", "ratio 0.99"], "storage": ["", "5 ms"]})
    second = merge_sections(first, ["# Performance figures"], {"storage": ["", "6 ms"], "solve": ["", "8.1 s"]})
    lines = second.splitlines()
    assert lines[0] == "# Performance figures" and "ratio 0.99" in lines and "6 ms" in lines and "8.1 s" in lines
    assert "5 ms" not in lines
    assert [x for x in lines if x.startswith("<!--")] == [
        "<!-- section overhead -->", "<!-- section storage -->", "<!-- section solve -->"]


def test_the_solve_section_takes_each_seeds_median_over_repeats(monkeypatch):
    from harness.perf import sections

    clock = {("a", 0): [4.0, 6.0, 5.0], ("a", 1): [8.0, 8.0, 9.0], ("b", 0): [2.0, 3.0, 2.5], ("b", 1): [3.0, 5.0, 4.0]}
    calls: dict[tuple[str, int], int] = {}

    def fake(study, seed):
        k = calls[(study, seed)] = calls.get((study, seed), -1) + 1
        seconds = clock[(study, seed)][k]
        return {"study": study, "seed": seed, "seconds": seconds, "steps": 10_000 * (seed + 1), "wall": 9.0,
                "final": 500.0, "stayed": True, "startup": 1.5, "process": 20.0, "exit": 0.1, "setup_seconds": 1.0,
                "learn_seconds": 10.0, "eval_seconds": 2.0, "final_eval_seconds": 0.3, "save_seconds": 0.01}

    monkeypatch.setattr(sections, "time_to_solve", fake)
    lines: list[str] = []
    sections.solve_section(["a", "b"], lines.append, seeds=range(2), repeats=3)
    assert [calls[k] for k in sorted(calls)] == [2, 2, 2, 2]  # three runs of each
    text = "\n".join(lines)
    assert "| a | 0 | 5.0 (4.0, 6.0, 5.0) | 10,000 |" in text
    assert "| b | 1 | 4.0 (3.0, 5.0, 4.0) | 20,000 |" in text
    # medians over the seeds' medians: a (5.0, 8.0) -> 6.5, b (2.5, 4.0) -> 3.25; each repeat alone: 3/6, 5/7, 3.25/7
    assert "b's median is 0.50 of a's (3.2 s vs 6.5 s; goal <= 0.5); in each repeat on its own: 0.42, 0.57, 0.46." in text
