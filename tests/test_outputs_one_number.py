"""What a newcomer looks at shows one number per run: the rooms world's random agent is the same 64.4 (its exact
expected return) in the table's IQM, its mean, its picture, and its SLM Lab strength is 0; the classic envs'
pictures give each algorithm its own panel and name each configuration by what it is.

The runs are the committed published ones, copied to a scratch results root.
"""
import shutil
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

from harness.reports import pictures
from harness.reports.plots import draw_curves
from harness.reports.rows import curves, legend_label, load_board, untrained

PUBLISHED = Path(__file__).resolve().parent.parent / "results" / "published" / "runs"


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    results = tmp_path_factory.mktemp("published")
    for name in ["rooms_qlearning", "rooms_random", "cartpole_dqn", "cartpole_a2c", "cartpole_ppo",
                 "cartpole_random"]:
        shutil.copytree(PUBLISHED / name, results / "runs" / name)
    (results / "studies" / "cartpole_dqn").mkdir(parents=True)  # the committed study, whose pick is a row
    shutil.copy(PUBLISHED.parent / "studies" / "cartpole_dqn" / "best.toml", results / "studies" / "cartpole_dqn")
    return load_board(results, warn=pytest.fail)


def test_the_random_agent_is_one_number_in_every_column_and_strength_zero(board):
    row = board.df[board.df["experiment"] == "rooms_random"].iloc[0]
    assert row["score_is_exact"]
    assert row["iqm"] == pytest.approx(64.4, abs=1e-3) and row["mean"] == pytest.approx(64.4, abs=1e-3) and row["std"] == pytest.approx(0)
    assert row["strength"] == 0.0
    assert all(row[k] is None or row[k] != row[k] for k in ("sample_efficiency", "stability", "consistency"))
    sampled = [r.final["mean_return"] for g in board.groups if g.name == "rooms_random" for r in g.runs]
    assert sampled != [64.4] * len(sampled)  # the sampled returns differ: the table no longer shows them


def test_the_picture_draws_the_random_agent_at_its_exact_score_across_the_axis(board):
    gs = board.groups_of("course/Rooms-v0")
    levels = untrained(gs)
    label = next(k for k in levels if k.startswith("rooms_random"))
    assert levels[label] == pytest.approx(64.4, abs=1e-3)
    fig, ax = plt.subplots()
    draw_curves(ax, curves(gs), untrained=levels)
    line = next(ln for ln in ax.get_lines() if str(ln.get_label()).startswith("rooms_random"))
    assert list(line.get_ydata()) == pytest.approx([64.4, 64.4], abs=1e-3)
    assert list(line.get_xdata()) == [0, 1]  # axhline: the whole width of the axis, in axes coordinates
    assert "no training: 64.4" in str(line.get_label())
    plt.close(fig)


def test_classic_curves_get_one_panel_per_algorithm_and_legends_say_what_each_configuration_is(board, tmp_path,
                                                                                                 monkeypatch):
    seen = {}

    def capture(panels, title, path, reference, levels, names, shared):
        seen.update(panels=panels, names=names, shared=shared)
        return path

    monkeypatch.setattr(pictures, "learning_curve_panels", capture)
    rows = board.df[board.df["env"] == "CartPole-v1"]
    pictures.curve_picture("CartPole-v1", rows, board.groups_of("CartPole-v1"), tmp_path / "c.png", 475.0)
    assert sorted(seen["panels"]) == ["A2C (500,000 steps)", "DQN (20,000, 50,000 steps)", "PPO (100,000 steps)"]
    assert [k.split(" ")[0] for k in seen["shared"]] == ["cartpole_random"]  # drawn in every panel
    shown = set(seen["names"].values())
    assert "cartpole_dqn (shipped)" in shown and "cartpole_random" in shown
    assert sum(s.startswith("cartpole_dqn (tuned, 20,000 steps, ") for s in shown) == 1  # the committed study's pick


def test_legend_labels():
    assert legend_label("cartpole_dqn", "555db8c46e", "shipped") == "cartpole_dqn (shipped)"
    assert legend_label("cartpole_dqn", "06a1645c25", "tuned by harness.tune cartpole_dqn; 20,000 steps (study file "
                        "50,000); batch_size=32") == "cartpole_dqn (tuned, 20,000 steps, 06a1645c25)"
    assert legend_label("cartpole_ppo", "51c0de5c7d", "eval_envs 1") == "cartpole_ppo (eval_envs 1, 51c0de5c7d)"


def test_an_interval_of_zero_width_is_still_drawn(tmp_path, monkeypatch):
    import pandas as pd

    from harness.reports import plots

    seen = {}
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.setdefault("fig", fig) and path)
    rows = pd.DataFrame({"algo": ["qlearning", "random"], "envs": [1, 1], "runs": [5, 5],
                         "normalised IQM": [1.0, 0.0], "CI low": [1.0, 0.0], "CI high": [1.0, 0.0]})
    plots.aggregate_intervals(rows, tmp_path / "a.png")
    ax = seen["fig"].axes[0]
    dots = [ln for ln in ax.get_lines() if ln.get_marker() == "o" and ln.get_markersize() >= 5]
    assert sorted(float(d.get_xdata()[0]) for d in dots) == [0.0, 1.0]
    assert {t.get_text() for t in ax.texts} == {"1.00 [1.00, 1.00]", "0.00 [0.00, 0.00]"}
    plt.close(seen["fig"])
