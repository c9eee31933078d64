"""The Experiment: everything a training run needs except its seed, as one typed object.

Train, tune, benchmark, validation all build Experiments and hand them with a seed to `harness.training.run`.
Hyperparameters keep SB3's own constructor names and plain TOML values (`policy_kwargs.net_arch = [64]` is
`policy_kwargs={"net_arch": [64]}`); they become SB3 objects only when a run starts (`harness.experiment.hyperparams.sb3_hyperparams`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the algorithm table imports SB3 (and torch); reports that only read runs never need it
    from harness.experiment.algorithms import AlgoSpec

VEC_ENV_KINDS = ("dummy", "subproc")


@dataclass
class Experiment:
    """One experiment, resolved: a study file (`studies/<name>.toml`) after every override."""

    name: str
    """Experiment name: the study file's stem (`cartpole_dqn`), or `<study>__<algo>` when `--algo` swapped the
    algorithm. Run folders live under `results/runs/<name>/`."""
    env_id: str
    """Gymnasium env id: `CartPole-v1`, `LunarLander-v3`, or a course world `course/<Name>-v0` (`import envs`)."""
    algo: str
    """Algorithm: `dqn`, `a2c`, `ppo` (SB3), `qlearning`, `epsilon_greedy`, `value_iteration`, `random` (the
    course's), or `package.module:ClassName` for your own `harness.course.Agent` subclass."""
    total_timesteps: int
    """Training budget in env steps, summed over the `n_envs` parallel envs. With `total_episodes` it is derived,
    not given: the step cap `total_episodes x the env's time limit`, which no run can exceed."""
    hyperparams: dict[str, Any] = field(default_factory=dict)
    """The algorithm's constructor arguments under SB3's names, as plain values (names for activations and
    optimizers, `{linear = [start, end]}` for schedules); checked against the constructor's signature."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for `gymnasium.make(env_id, **env_kwargs)`, e.g. `{layout = "six_state"}`."""
    policy: str = "MlpPolicy"
    """SB3 policy name; `none` for algorithms without policy classes (the course agents)."""
    n_envs: int = 1
    """Parallel training envs (SB3's make_vec_env), seeded seed, seed+1, ..."""
    vec_env: str = "dummy"
    """How the training envs are stepped: `dummy` (in this process, SB3's DummyVecEnv) or `subproc`."""
    eval_freq: int = 10_000
    """Env steps (summed over the envs) between periodic evaluations; 0 = the final evaluation only. The first
    evaluation is at step 0 (the untrained policy)."""
    eval_episodes: int = 10
    """Deterministic episodes per periodic evaluation, on a separate evaluation env."""
    final_eval_episodes: int = 20
    """Deterministic episodes of the final evaluation of the last policy: the run's score."""
    eval_envs: int = 1
    """Evaluation envs stepped together (a DummyVecEnv, one policy call per step for all of them; SB3's
    evaluate_policy splits the episodes evenly between them, RL Zoo's `--n-eval-envs`). Env i is seeded
    eval seed + i. 1 (the default, and how every run before it was made) plays the episodes one after another on
    one env; more gives the same number of episodes from different start states, much faster for a neural policy.
    Capped at the number of episodes."""
    total_episodes: int = 0
    """Training budget in episodes instead of env steps (0: the budget is `total_timesteps`), as lecture notes 000
    and 002 count training. The course agents only (they stop after that many finished episodes, through SB3's own
    `StopTrainingOnMaxEpisodes`); SB3's algorithms are refused, as their schedules (exploration_fraction, learning
    rate, PPO's rollouts) are fractions of a step budget. The env must have a time limit: `total_timesteps`
    becomes the cap `total_episodes x max_episode_steps`."""
    description: str = ""
    """One line saying what the experiment is and where its values come from (not part of the config-id)."""
    tensorboard: bool = False
    """Also write TensorBoard event files (SB3's training logs and every evaluation) to the run folder's
    `tensorboard/` (`tensorboard --logdir results/runs`). Needs `pip install -e .[tensorboard]`; changes nothing
    a run computes, so it is not part of the config-id either."""

    def budget(self) -> str:
        """The budget as a reader wants it: "80 episodes" or "50,000 steps"."""
        return f"{self.total_episodes:,} episodes" if self.total_episodes else f"{self.total_timesteps:,} steps"

    # ---- identity -------------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Experiment:
        """Rebuild an Experiment from a run folder's experiment.toml (no validation: the run already happened)."""
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})

    def config_id(self) -> str:
        """Short hash of everything that changes results (not the name or description): runs with different
        hyperparameters never share a folder, and the same configuration always lands in the same one."""
        d = self.to_dict()
        for key in NOT_IN_CONFIG_ID:
            d.pop(key)
        for key, old in ADDED_FIELDS.items():  # a field added later enters only when it changes something
            if d.get(key) == old:
                d.pop(key)
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:10]

    # ---- what SB3 gets --------------------------------------------------------------------------------------
    def algo_spec(self) -> AlgoSpec:
        from harness.experiment.algorithms import get_algo

        return get_algo(self.algo)


NOT_IN_CONFIG_ID = ("name", "description", "tensorboard")
"""Fields that change nothing a run computes: equal configurations share run folders whatever these say."""
ADDED_FIELDS: dict[str, Any] = {"eval_envs": 1, "total_episodes": 0}
"""Fields added after runs were published, with the value that reproduces those runs: at that value a field is
left out of the config-id, so every configuration made before it keeps its id and its run folders."""
EXPERIMENT_FIELDS = [f.name for f in dataclasses.fields(Experiment) if f.name not in ("name", "hyperparams")]
"""Keys an `[experiment]` table may hold (and `--set` keys that set a field rather than a hyperparameter)."""
REQUIRED_FIELDS = ("env_id", "algo")
"""Besides exactly one budget: total_timesteps or total_episodes."""
BUDGET_FIELDS = ("total_timesteps", "total_episodes")
PARAMS_EXPERIMENT_FIELDS = ("total_timesteps", "n_envs", "eval_freq", "eval_episodes", "final_eval_episodes",
                            "eval_envs")
"""Fields a `--params` file's `[experiment]` table may set: the budget and evaluation schedule it was tuned with."""
