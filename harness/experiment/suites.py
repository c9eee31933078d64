"""Benchmark suites: `studies/suites/<name>.toml`, each a list of experiments (optionally with the same overrides
`harness.train` takes) and/or other suites to include.

    description = "..."
    include = ["course", "classic"]        # other suites, run first, in order
    experiments = ["cartpole_dqn", ...]    # studies/<name>.toml as they are
    results = "smoke"                      # optional: a sub-folder of the results root for this suite's runs
    seeds = "0"                            # optional: the default seeds (else 0-4); --seeds overrides
    [[runs]]                               # an experiment with overrides (lowest precedence first)
    experiment = "cartpole_dqn"
    timesteps = 2_000                      # like --timesteps
    set = ["eval_freq=1000"]               # like --set, one string per override
    seeds = "0-9"                          # optional: this experiment's own seeds (else the suite's)
    params = "results/published/studies/cartpole_dqn/best.toml"   # like --params: a study's best.toml
                                           # (a path relative to the project's root, or absolute)

`--seeds` on the command line replaces every seed spec of the suite, its default and the entries' own.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from harness.common.errors import UserError, suggest
from harness.common.paths import PROJECT_ROOT, STUDIES_DIR
from harness.experiment.experiment import Experiment
from harness.experiment.files import read_toml
from harness.experiment.overrides import build_experiment
from harness.experiment.seeds import parse_seeds

SUITES_DIR = STUDIES_DIR / "suites"
SUITE_KEYS = {"description", "include", "experiments", "runs", "results", "seeds", "figure"}
FIGURES = ("testbed",)
"""Pictures a suite may draw when it finishes (`figure = "testbed"`: Sutton & Barto's Figure 2.2)."""
DEFAULT_SEEDS = "0-4"
RUN_KEYS = {"experiment", "timesteps", "set", "seeds", "params"}


@dataclass
class Entry:
    """One experiment of a suite: an `experiments` name, or a `[[runs]]` table with overrides."""

    experiment: str
    """Experiment name (studies/<name>.toml)."""
    timesteps: int | None = None
    """Like --timesteps: the budget in env steps (None: the study file's)."""
    sets: list[str] = field(default_factory=list)
    """Like --set, one "key=value" string per override."""
    seeds: str | None = None
    """This entry's own seed spec (None: the suite's)."""
    params: str | None = None
    """Like --params: a best.toml whose configuration this entry trains (relative to the project's root)."""


@dataclass
class Suite:
    """A suite file, its includes flattened in order."""

    name: str
    description: str
    entries: list[Entry]
    results: str | None = None
    """Sub-folder of the results root for this suite's runs (smoke keeps its own), or None for the root."""
    seeds: str = DEFAULT_SEEDS
    """The suite's default seeds (a seed spec); --seeds overrides."""
    figure: str | None = None
    """A picture drawn from the suite's runs when it finishes (one of FIGURES), or None."""


def suite_names(suites_dir: Path = SUITES_DIR) -> list[str]:
    return sorted(p.stem for p in Path(suites_dir).glob("*.toml"))


def suite_file(name: str, suites_dir: Path = SUITES_DIR) -> Path:
    """The file of suite `name` (a name in `suites_dir`, or a path to a .toml file), or a UserError that names the
    suites there are. Cheap: a command checks its suite with it before anything heavy is imported."""
    if name.endswith(".toml"):
        path = Path(name)
        if not path.is_file():
            raise UserError(f"suite file not found: {path}")
        return path
    names = suite_names(suites_dir)
    if name not in names:
        raise UserError(f"unknown suite {name!r}{suggest(name, names)}; available: {', '.join(names) or 'none'}")
    return Path(suites_dir) / f"{name}.toml"


def load_suite(name: str, suites_dir: Path = SUITES_DIR, _stack: tuple[str, ...] = ()) -> Suite:
    """A suite by name, or by path to a .toml file (whose includes are then looked up beside it)."""
    path = suite_file(name, suites_dir)
    name, suites_dir = path.stem, path.parent
    if name in _stack:
        raise UserError(f"suite {name!r} includes itself: {' -> '.join((*_stack, name))}")
    data = read_toml(path, "suite")
    where = f"suite {name} ({path})"
    unknown = set(data) - SUITE_KEYS
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(SUITE_KEYS))}")
    entries: list[Entry] = []
    for inc in _str_list(data.get("include", []), f"{where}: include"):
        entries += load_suite(inc, suites_dir, (*_stack, name)).entries
    entries += [Entry(e) for e in _str_list(data.get("experiments", []), f"{where}: experiments")]
    runs = data.get("runs", [])
    if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
        raise UserError(f"{where}: runs must be an array of tables ([[runs]])")
    for i, r in enumerate(runs):
        bad = set(r) - RUN_KEYS
        if bad or "experiment" not in r:
            raise UserError(f"{where}: runs[{i}] needs `experiment` and may have only {', '.join(sorted(RUN_KEYS))}"
                            + (f"; got {', '.join(sorted(bad))}" if bad else ""))
        steps = r.get("timesteps")
        if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
            raise UserError(f"{where}: runs[{i}].timesteps must be an integer >= 1, got {steps!r}")
        own = r.get("seeds")
        if own is not None:
            try:
                parse_seeds(str(own))
            except UserError as exc:
                raise UserError(f"{where}: runs[{i}].seeds: {exc}") from None
        params = r.get("params")
        if params is not None and (not isinstance(params, str) or not params.endswith(".toml")):
            raise UserError(f"{where}: runs[{i}].params must be the path of a best.toml, got {params!r}")
        entries.append(Entry(str(r["experiment"]), steps, _str_list(r.get("set", []), f"{where}: runs[{i}].set"),
                             None if own is None else str(own), params))
    if not entries:
        raise UserError(f"{where} lists no experiments")
    results = data.get("results")
    if results is not None and (not isinstance(results, str) or not results or Path(results).is_absolute()
                                or ".." in Path(results).parts):
        raise UserError(f"{where}: results must be a relative folder name inside the results root, got {results!r}")
    seeds = data.get("seeds", DEFAULT_SEEDS)
    try:
        parse_seeds(str(seeds))
    except UserError as exc:
        raise UserError(f"{where}: {exc}") from None
    figure = data.get("figure")
    if figure is not None and figure not in FIGURES:
        raise UserError(f"{where}: figure must be one of {', '.join(FIGURES)}, got {figure!r}")
    return Suite(name, str(data.get("description", "")), entries, results, str(seeds), figure)


def _str_list(value: object, what: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise UserError(f"{what} must be a list of strings, got {value!r}")
    return list(value)


def experiments(suite: Suite) -> list[Experiment]:
    """Every entry resolved and validated (env kwargs checked by building the env once), duplicates dropped."""
    return [exp for exp, _ in experiments_with_seeds(suite)]


def experiments_with_seeds(suite: Suite, seeds: list[int] | None = None) -> list[tuple[Experiment, list[int]]]:
    """Every entry resolved and validated, with the seeds it runs: `seeds` (--seeds) when given, else the entry's
    own, else the suite's. An experiment listed twice runs the union of its seeds once."""
    out: dict[tuple[str, str], tuple[Experiment, set[int]]] = {}
    for e in suite.entries:
        try:
            exp = build_experiment(e.experiment, timesteps=e.timesteps, sets=e.sets, check_env=True,
                                   params_file=None if e.params is None else str(PROJECT_ROOT / e.params))
        except UserError as exc:
            raise UserError(f"suite {suite.name}, experiment {e.experiment}: {exc}") from None
        own = seeds if seeds is not None else parse_seeds(e.seeds or suite.seeds)
        out.setdefault((exp.name, exp.config_id()), (exp, set()))[1].update(own)
    return [(exp, sorted(s)) for exp, s in out.values()]
