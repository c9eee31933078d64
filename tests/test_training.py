"""Real, short training runs through run(): complete run folders, SB3 reloads, determinism, skip and resume."""
import json

import numpy as np
import pandas as pd
import pytest
from stable_baselines3 import A2C, DQN, PPO

from harness.experiment import build_experiment
from harness.experiment.envs import make_envs
from harness.training import runfolder
from harness.training.run import run

ALGOS = {"dqn": DQN, "a2c": A2C, "ppo": PPO}


def tiny(name: str, timesteps: int = 2000, **sets):
    base = {"eval_freq": 1000, "eval_episodes": 3, "final_eval_episodes": 5}
    return build_experiment(name, timesteps=timesteps, sets=[f"{k}={v}" for k, v in {**base, **sets}.items()])


@pytest.mark.parametrize("algo", ["dqn", "a2c", "ppo"])
def test_short_run_makes_a_complete_folder_that_sb3_loads(algo, results):
    exp = tiny(f"cartpole_{algo}")
    res = run(exp, seed=3, results=results)
    path = res.path
    assert path == results / "runs" / f"cartpole_{algo}" / exp.config_id() / "seed_3"
    for name in ("experiment.toml", "meta.json", "evaluations.csv", "final.json", "model.zip", "complete"):
        assert (path / name).is_file(), name
    assert list((path / "monitor").glob("*.monitor.csv"))
    meta = json.loads((path / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 3 and meta["config_id"] == exp.config_id()
    assert meta["fps"] > 0 and meta["wall_seconds"] > 0 and meta["packages"]["stable-baselines3"]
    for key in ("git", "command", "started_at", "ended_at", "eval_seed", "final_eval_seed"):
        assert key in meta
    curve = pd.read_csv(path / "evaluations.csv")
    assert curve["timesteps"].iloc[0] == 0 and curve["timesteps"].is_monotonic_increasing and len(curve) >= 3
    final = json.loads((path / "final.json").read_text())
    assert final["episodes"] == 5 and len(final["returns"]) == 5
    assert final["mean_return"] == pytest.approx(np.mean(final["returns"]))

    model = ALGOS[algo].load(path / "model.zip", device="cpu")
    env = make_envs(exp.env_id, {}, 1, seed=0)
    action, _ = model.predict(env.reset(), deterministic=True)
    assert env.action_space.contains(int(action[0]))

    loaded = runfolder.load_run(path)
    assert loaded.complete and loaded.experiment.to_dict() == exp.to_dict()


@pytest.mark.slow
def test_same_seed_twice_gives_identical_curves(tmp_path):
    exp = tiny("cartpole_dqn", timesteps=2500, gradient_steps=16)  # sampling, updates, evaluations: a fifth of the cost
    a = run(exp, seed=7, results=tmp_path / "a")
    b = run(exp, seed=7, results=tmp_path / "b")
    c = run(exp, seed=8, results=tmp_path / "c")
    curve = lambda r: pd.read_csv(r.path / "evaluations.csv")  # noqa: E731
    pd.testing.assert_frame_equal(curve(a), curve(b))
    assert json.loads((a.path / "final.json").read_text())["returns"] == \
        json.loads((b.path / "final.json").read_text())["returns"]
    assert not curve(a).equals(curve(c))


def test_complete_runs_are_skipped_and_incomplete_ones_redone(results):
    exp = tiny("cartpole_ppo", timesteps=1024)
    first = run(exp, seed=0, results=results)
    stamp = (first.path / "complete").stat().st_mtime_ns
    again = run(exp, seed=0, results=results)
    assert again.skipped and (first.path / "complete").stat().st_mtime_ns == stamp

    (first.path / "complete").unlink()  # as a crash would leave it
    (first.path / "stale.txt").write_text("left over")
    redone = run(exp, seed=0, results=results)
    assert not redone.skipped and runfolder.is_complete(redone.path)
    assert not (redone.path / "stale.txt").exists()

    forced = run(exp, seed=0, results=results, force=True)
    assert not forced.skipped


def test_different_hyperparameters_never_share_a_folder(results):
    a = run(tiny("cartpole_ppo", timesteps=512), seed=0, results=results)
    b = run(tiny("cartpole_ppo", timesteps=512, gamma=0.9), seed=0, results=results)
    assert a.path != b.path and a.path.parent.parent == b.path.parent.parent


def test_lunarlander_env_and_short_run(results):
    env = make_envs("LunarLander-v3", {}, 2, seed=0)
    obs = env.reset()
    assert obs.shape == (2, 8) and env.action_space.n == 4
    env.close()
    exp = tiny("lunarlander_a2c", timesteps=800, eval_freq=400, eval_episodes=1, final_eval_episodes=1)
    res = run(exp, seed=0, results=results)
    assert runfolder.is_complete(res.path) and np.isfinite(res.final_mean)


def test_evaluation_hook_sees_every_evaluation_and_can_stop(results):
    seen = []
    exp = tiny("cartpole_dqn", timesteps=5000)

    def hook(t, mean):
        seen.append((t, mean))
        return t < 2000  # stop after the evaluation at 2000 steps

    res = run(exp, seed=0, results=results, on_evaluation=hook)
    assert [t for t, _ in seen] == [0, 1000, 2000]
    assert json.loads((res.path / "final.json").read_text())["timesteps"] < 5000


def test_an_interrupt_that_surfaces_as_a_cleanups_error_marks_the_run_interrupted(results):
    """A SIGTERM inside np.savez (SB3's EvalCallback writing evaluations.npz) came out of the run as the zip's
    "ValueError: Can't close the ZIP file ...", the KeyboardInterrupt only its context: the run said "failed" and a
    killed suite's test flaked. The run is interrupted, and says so to its caller too."""
    exp = tiny("cartpole_dqn", timesteps=5000)

    def hook(t, mean):
        if t < 1000:
            return True
        try:
            raise KeyboardInterrupt("signal 15")  # what cli's SIGTERM handler raises, landing mid-write
        finally:
            raise ValueError("Can't close the ZIP file while there is an open writing handle on it.")

    with pytest.raises(KeyboardInterrupt, match="signal 15"):
        run(exp, seed=0, results=results, on_evaluation=hook)
    path = results / "runs" / "cartpole_dqn" / exp.config_id() / "seed_0"
    meta = json.loads((path / "meta.json").read_text())
    assert meta["status"] == "interrupted" and "surfacing as ValueError" in meta["error"], meta["error"]
    assert not runfolder.is_complete(path)


def test_sb3_writes_nothing_outside_the_run_folder(tmp_path, monkeypatch):
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where SB3's default logger would make SB3-<date>/
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    exp = build_experiment("cartpole_dqn", timesteps=300, sets=["learning_starts=100", "eval_freq=150",
                                                                 "eval_episodes=1", "final_eval_episodes=1"])
    run(exp, 0, tmp_path / "results")
    assert not list(scratch.glob("SB3-*")), list(scratch.iterdir())


@pytest.mark.parametrize("name,sets", [
    ("cartpole_ppo", ["n_steps=64", "batch_size=32", "eval_freq=256", "eval_episodes=2", "final_eval_episodes=1"]),
    ("rooms_qlearning", ["eval_freq=500"]),  # a course agent: our evaluations go to TensorBoard too
])
def test_tensorboard_event_files_hold_training_logs_and_every_evaluation(name, sets, results):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    plain = build_experiment(name, timesteps=1024 if name == "cartpole_ppo" else 1500, sets=sets)
    exp = build_experiment(name, timesteps=plain.total_timesteps, sets=[*sets, "tensorboard=true"])
    assert exp.config_id() == plain.config_id()  # logging changes nothing a run computes
    res = run(exp, seed=0, results=results)
    logs = res.path / runfolder.TENSORBOARD_DIR
    assert list(logs.glob("events.out.tfevents.*"))
    events = EventAccumulator(str(logs))
    events.Reload()
    evals = pd.read_csv(res.path / runfolder.EVALUATIONS)
    logged = events.Scalars("eval/mean_reward")
    assert [e.step for e in logged] == evals["timesteps"].tolist()
    assert np.allclose([e.value for e in logged], evals["mean_return"])
    if name == "cartpole_ppo":
        assert "train/value_loss" in events.Tags()["scalars"]  # SB3's own training logs


def test_tensorboard_needs_a_boolean():
    from harness.common.errors import UserError

    with pytest.raises(UserError, match="tensorboard must be true or false"):
        build_experiment("cartpole_ppo", sets=["tensorboard=yes"])


def test_a_run_folder_is_synced_to_disk_before_its_complete_marker(results, monkeypatch):
    """Run folders skip the fsync per file and make everything durable with one filesystem sync: it must come after
    every other file is written and before `complete`, or a power cut could leave a marker vouching for nothing."""
    from harness.common import fileio
    from harness.training import run as run_module

    seen: list[set[str]] = []
    real = fileio.sync_filesystem

    def spy(path):
        seen.append({p.relative_to(path).as_posix() for p in path.rglob("*") if p.is_file()})
        real(path)

    monkeypatch.setattr(run_module, "sync_filesystem", spy)
    res = run(tiny("gridworld_qlearning"), seed=0, results=results)
    (files,) = seen
    assert runfolder.COMPLETE not in files
    on_disk = {p.relative_to(res.path).as_posix() for p in res.path.rglob("*") if p.is_file()}
    assert on_disk - files == {runfolder.COMPLETE}


def test_sync_filesystem_falls_back_to_an_fsync_per_file(tmp_path, monkeypatch):
    from harness.common import fileio

    (tmp_path / "sub").mkdir()
    fileio.write_text(tmp_path / "sub" / "a.txt", "a", durable=False)
    synced: list[int] = []
    real_fsync = fileio.os.fsync
    monkeypatch.setattr(fileio, "_SYNCFS", None)
    monkeypatch.setattr(fileio.os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd)))
    fileio.sync_filesystem(tmp_path)
    assert len(synced) == 3  # the file, its folder and the folder itself
