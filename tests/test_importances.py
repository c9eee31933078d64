"""Parameter importances in a study's report: Optuna's ranking, except where every trial scored the same."""
import optuna

from harness.tuning.claims import importances
from harness.tuning.plots import write_plots


def _study(values):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=0))
    for v in values:
        t = study.ask()
        t.suggest_float("learning_rate", 1e-4, 1.0, log=True)
        t.suggest_float("gamma", 0.9, 0.999)
        study.tell(t, v)
    return study


def test_a_tie_has_no_importances_and_no_importance_picture(tmp_path):
    study = _study([100.0] * 6)  # a course world every configuration solves
    imp = importances(study)
    assert imp is not None and not imp.values and imp.complete == 6
    assert imp.error == "every complete trial scored 100.00, so no parameter explains a difference"
    made = write_plots(study, tmp_path)
    assert "param_importances.png" not in made and not (tmp_path / "param_importances.png").exists()
    assert "optimization_history.png" in made


def test_trials_that_differ_are_ranked():
    imp = importances(_study([10.0, 50.0, 20.0, 90.0, 40.0, 70.0]))
    assert imp is not None and not imp.error and set(imp.values) == {"learning_rate", "gamma"}
    assert abs(sum(imp.values.values()) - 1.0) < 1e-6
