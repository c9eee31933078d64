"""Study files, overrides and their precedence, validation of every bad input, config-id stability."""
import pytest

from harness.common.errors import UserError
from harness.experiment import Experiment, build_experiment, experiment_names, load_experiment_file
from harness.experiment.hyperparams import sb3_hyperparams
from harness.experiment.overrides import parse_set, parse_value
from harness.experiment.seeds import parse_seeds
from harness.experiment.validate import validate

SHIPPED = ["cartpole_dqn", "cartpole_a2c", "cartpole_ppo", "lunarlander_dqn", "lunarlander_a2c", "lunarlander_ppo",
           "cartpole_dqn_book"]


def test_every_shipped_study_loads_and_validates():
    names = experiment_names()
    for name in SHIPPED:
        assert name in names
        exp, _ = load_experiment_file(name)
        assert exp.name == name and exp.total_timesteps > 0


def test_rl_zoo_defaults_for_dqn_cartpole():
    exp, _ = load_experiment_file("cartpole_dqn")
    assert exp.env_id == "CartPole-v1" and exp.algo == "dqn" and exp.total_timesteps == 50_000
    hp = exp.hyperparams
    assert hp["learning_rate"] == 2.3e-3 and hp["batch_size"] == 64 and hp["buffer_size"] == 100_000
    assert hp["learning_starts"] == 1000 and hp["gamma"] == 0.99 and hp["target_update_interval"] == 10
    assert hp["train_freq"] == 256 and hp["gradient_steps"] == 128
    assert hp["exploration_fraction"] == 0.16 and hp["exploration_final_eps"] == 0.04
    assert hp["policy_kwargs"] == {"net_arch": [256, 256]}


def test_book_agent_maps_seed_004_values():
    exp, _ = load_experiment_file("cartpole_dqn_book")
    hp = exp.hyperparams
    assert hp["gamma"] == 0.95 and hp["learning_rate"] == 1e-3 and hp["buffer_size"] == 2000
    assert hp["batch_size"] == 32 and hp["exploration_initial_eps"] == 1.0 and hp["exploration_final_eps"] == 0.01
    assert hp["policy_kwargs"] == {"net_arch": [32, 32], "activation_fn": "relu"}
    sb3 = sb3_hyperparams(exp)
    assert sb3["train_freq"] == (1, "episode")  # TOML list -> the tuple SB3 wants


@pytest.mark.parametrize("text,expected", [
    ("3e-4", 3e-4), ("64", 64), ("[64, 64]", [64, 64]), ("true", True), ('"x"', "x"), ("tanh", "tanh"),
    ("{linear = [1e-3, 0.0]}", {"linear": [1e-3, 0.0]}), ('{"pi": [64], "vf": [64]}', {"pi": [64], "vf": [64]}),
    ("8x8", "8x8"), ("maps/my_map.txt", "maps/my_map.txt"), ("./best.toml", "./best.toml"),  # plain words, paths
])
def test_parse_value_literals(text, expected):
    assert parse_value(text) == expected


@pytest.mark.parametrize("item", ["learning_rate", "=3", "learning_rate=", "policy_kwargs..x=1", "lr=[64,64",
                                  "a b=1", "x=1 2"])
def test_malformed_set_is_rejected(item):
    with pytest.raises(UserError):
        parse_set(item)


def test_override_precedence_file_params_set(tmp_path):
    params = tmp_path / "best.toml"
    params.write_text('[hyperparams]\nlearning_rate = 1e-4\nbatch_size = 128\n[validation]\nscore = 1.0\n')
    exp = build_experiment("cartpole_dqn", params_file=params, sets=["batch_size=32"], timesteps=1234)
    assert exp.hyperparams["learning_rate"] == 1e-4   # --params beats the study file
    assert exp.hyperparams["batch_size"] == 32        # --set beats --params
    assert exp.hyperparams["gamma"] == 0.99           # untouched keys keep the study file's values
    assert exp.hyperparams["policy_kwargs"] == {"net_arch": [256, 256]}
    assert exp.total_timesteps == 1234


def test_set_nested_policy_kwargs_merges_and_experiment_fields():
    exp = build_experiment("lunarlander_a2c", timesteps=50_000,
                           sets=["learning_rate=3e-4", "policy_kwargs.net_arch=[64,64]", "n_envs=4"])
    assert exp.hyperparams["learning_rate"] == 3e-4
    assert exp.hyperparams["policy_kwargs"] == {"net_arch": [64, 64]}
    assert exp.n_envs == 4 and exp.total_timesteps == 50_000


def test_params_file_without_table_is_all_hyperparams(tmp_path):
    params = tmp_path / "p.toml"
    params.write_text("gamma = 0.9\n")
    assert build_experiment("cartpole_ppo", params_file=params).hyperparams["gamma"] == 0.9


@pytest.mark.parametrize("kwargs,message", [
    (dict(name="cartpol_dqn"), "did you mean: cartpole_dqn"),
    (dict(name="cartpole_dqn", sets=["learning_rat=1e-3"]), "unknown hyperparameter 'learning_rat'"),
    (dict(name="cartpole_dqn", sets=["batch_size=abc"]), "batch_size: expected an integer"),
    (dict(name="cartpole_dqn", sets=["batch_size=6.5"]), "batch_size: expected an integer"),
    (dict(name="cartpole_dqn", sets=["gamma=true"]), "gamma: expected a number"),
    (dict(name="cartpole_dqn", sets=["policy_kwargs.activation_fn=swish"]), "allowed: relu, tanh"),
    (dict(name="cartpole_dqn", sets=["policy_kwargs.net_arc=[64]"]), "unknown policy_kwargs key 'net_arc'"),
    (dict(name="cartpole_dqn", sets=["net_arch=[64]"]),
     "unknown hyperparameter 'net_arch' for dqn (a keyword of its MlpPolicy: write policy_kwargs.net_arch); valid:"),
    (dict(name="rooms_qlearning", sets=["net_arch=[64]"]), "unknown hyperparameter 'net_arch' for qlearning"),
    (dict(name="cartpole_dqn", sets=["env_id=CartPole-v9"]), "unknown env id 'CartPole-v9'"),
    (dict(name="cartpole_dqn", sets=["algo=dqm"]), "unknown algorithm 'dqm'"),
    (dict(name="cartpole_dqn", sets=["policy=CnnPolicyy"]), "unknown policy"),
    (dict(name="cartpole_dqn", timesteps=-5), "total_timesteps must be an integer >= 1"),
    (dict(name="cartpole_dqn", sets=["vec_env=threads"]), "vec_env must be one of dummy, subproc"),
    (dict(name="cartpole_dqn", sets=["learning_rate={linear = [1, 0, 2]}"]), "end_fraction"),
    (dict(name="cartpole_dqn", sets=["learning_rate={cosine = [1, 0]}"]), "a schedule is"),
    (dict(name="cartpole_dqn", sets=["device=cuda"]), "unknown hyperparameter 'device'"),
    (dict(name="cartpole_dqn", params_file="no/such/best.toml"), "--params file not found"),
    (dict(name="cartpole_dqn", sets=["env_kwargs.gravity=1"], check_env=True),
     "unknown env kwarg 'gravity' for CartPole-v1; valid: disable_env_checker, max_episode_steps, render_mode, "
     "sutton_barto_reward"),
    (dict(name="gridworld_value_iteration", sets=["env_kwargs.layot=x"], check_env=True),
     "unknown env kwarg 'layot' for course/GridWorld-v0 (did you mean: layout?)"),
    (dict(name="gridworld_value_iteration", sets=["env_kwargs.layout=nope"], check_env=True),
     "cannot make course/GridWorld-v0 with env_kwargs {'layout': 'nope'}: unknown layout preset 'nope'"),
    (dict(name="cartpole_ppo", sets=["n_env=4"]), "unknown hyperparameter 'n_env' for ppo (did you mean: n_envs"),
])
def test_bad_input_is_one_clear_error(kwargs, message):
    with pytest.raises(UserError, match=None) as info:
        build_experiment(**kwargs)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_hyperparameter_lists_the_valid_ones():
    with pytest.raises(UserError) as info:
        build_experiment("cartpole_ppo", sets=["n_step=16"])
    text = str(info.value)
    assert "did you mean: n_steps" in text
    for name in ("batch_size", "clip_range", "gae_lambda", "n_epochs", "learning_rate"):
        assert name in text


def test_study_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[experiment]\nenv_id = "CartPole-v1"\nalgo = "dqn"\ntotal_timesteps = 10\nevalfreq = 5\n')
    with pytest.raises(UserError, match="unknown \\[experiment\\] key 'evalfreq'"):
        load_experiment_file(str(bad))
    bad.write_text("[experiment\n")
    with pytest.raises(UserError, match="not valid TOML"):
        load_experiment_file(str(bad))
    bad.write_text('[experiment]\nenv_id = "CartPole-v1"\n')
    with pytest.raises(UserError, match="needs algo"):
        load_experiment_file(str(bad))


def test_config_id_is_stable_and_sensitive():
    a = build_experiment("cartpole_dqn")
    b = build_experiment("cartpole_dqn", sets=["buffer_size=1e5"])  # float spelling of the same int
    assert a.config_id() == b.config_id()
    assert len(a.config_id()) == 10
    # key order and the experiment's name do not matter; any value does
    c = Experiment(**{**a.to_dict(), "name": "other", "hyperparams": dict(reversed(a.hyperparams.items()))})
    assert validate(c).config_id() == a.config_id()
    assert build_experiment("cartpole_dqn", sets=["gamma=0.98"]).config_id() != a.config_id()
    assert build_experiment("cartpole_dqn", timesteps=100).config_id() != a.config_id()
    # a pinned value (the committed runs of results/runs/cartpole_dqn/555db8c46e): changing how ids are computed,
    # or the shipped configuration, would orphan every existing run folder
    assert a.config_id() == "555db8c46e"


@pytest.mark.parametrize("text,expected", [("0", [0]), ("0-4", [0, 1, 2, 3, 4]), ("3,1,2", [1, 2, 3]),
                                           ("0-1,5-6", [0, 1, 5, 6])])
def test_parse_seeds(text, expected):
    assert parse_seeds(text) == expected


@pytest.mark.parametrize("text", ["4-0", "-1", "a", "1-", "", "1.5"])
def test_bad_seeds(text):
    with pytest.raises(UserError):
        parse_seeds(text)


def test_python_api_takes_set_keys_as_python_values():
    from harness import api

    by_api = api.experiment("cartpole_ppo", timesteps=1000, sets={"policy_kwargs.net_arch": [64],
                                                                  "learning_rate": {"linear": [1e-3, 0]},
                                                                  "policy_kwargs.activation_fn": "tanh"})
    by_flags = build_experiment("cartpole_ppo", timesteps=1000, sets=["policy_kwargs.net_arch=[64]",
                                "learning_rate={linear = [1e-3, 0]}", "policy_kwargs.activation_fn=tanh"])
    assert by_api.config_id() == by_flags.config_id()
    with pytest.raises(UserError, match="unknown hyperparameter 'learning_rat'"):
        api.experiment("cartpole_ppo", sets={"learning_rat": 1})
    with pytest.raises(UserError, match="seeds is empty"):
        api.train("cartpole_ppo", seeds=[])


@pytest.mark.parametrize("timesteps,learning_starts,fix", [
    (1280, 1000, 100),     # 280 steps of learning: evaluations at 1,100 and 1,200 (once this said eval_freq=1)
    (1500, 1000, 200),     # at 1,200 and 1,400
    (20_000, 1000, 9_500),
    (1001, 1000, None),    # one step of learning cannot hold two evaluations
])
def test_too_few_evaluations_suggests_the_largest_round_eval_freq_that_works(timesteps, learning_starts, fix):
    from harness.experiment.evaluations import too_few_evaluations, trained_evaluations

    exp = build_experiment("cartpole_dqn", timesteps=timesteps,
                           sets=[f"learning_starts={learning_starts}", f"eval_freq={timesteps + 1}"])
    message = too_few_evaluations(exp)
    assert message is not None and "leave 0 evaluation(s)" in message
    if fix is None:
        assert "raise --timesteps" in message and "eval_freq=" not in message.split(";")[1]
        return
    assert message.endswith(f"set --set eval_freq={fix} (or raise --timesteps)"), message
    fixed = build_experiment("cartpole_dqn", timesteps=timesteps,
                             sets=[f"learning_starts={learning_starts}", f"eval_freq={fix}"])
    assert too_few_evaluations(fixed) is None and len(trained_evaluations(fixed)) == 2  # two: no more than it needs


@pytest.mark.parametrize("values,text", [([0, 1, 2, 3, 4], "0-4"), ([0, 2, 7], "0,2,7"), ([0, 1, 5], "0,1,5"),
                                         ([*range(10, 26), *range(34, 42)], "10-25,34-41"), ([5], "5"),
                                         ([], "none"), ([3, 2, 1], "3,2,1")])
def test_seeds_are_shown_as_the_commands_take_them(values, text):
    """A table's seeds, shown so that a reader can paste them back into --seeds: runs of three or more as ranges
    (a list of 24 scattered sampler seeds was unreadable), the order kept."""
    from harness.common.format import seeds
    from harness.experiment.seeds import parse_seeds

    assert seeds(values) == text
    assert not values or parse_seeds(text) == sorted(values)
