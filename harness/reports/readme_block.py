"""The published summary: the block between `<!-- published:start -->` and `<!-- published:end -->` of
results/published/README.md (beside the results it describes), written by `python -m harness.leaderboard
--published --readme results/published/README.md` from the run folders and the suite record, so every figure in it
comes from a command.

It holds one table (env x algorithm family, the shipped configurations only: each study file's own config), the
targets of the published benchmark, met or missed, and how long the suite took on what machine.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd

from harness.common.errors import UserError
from harness.common.fileio import write_text
from harness.common.format import duration
from harness.common.format import seeds as seed_text
from harness.reports.rows import shipped
from harness.reports.zoo import REPORTED, compare, zoo_line, zoo_scores
from harness.training.provenance import describe_machine

START, END = "<!-- published:start -->", "<!-- published:end -->"
SOLVED = 475.0
FAMILY_ORDER = ["value-based", "policy-gradient", "tabular", "planner", "random"]


def summary_table(df: pd.DataFrame) -> str:
    rows = shipped(df)
    cells: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for r in rows.itertuples():
        text = f"{r.iqm:.4g} [{r.iqm_low:.4g}, {r.iqm_high:.4g}]"
        if r.normalised_iqm is not None and r.normalised_iqm == r.normalised_iqm:
            text += f" ({r.normalised_iqm:.2f})"
        if r.seeds != 5:
            text += f" n={r.seeds}"
        col = (r.algo.upper() if r.family in ("value-based", "policy-gradient")
               else "random" if r.family == "random" else f"{r.family} ({r.algo})")
        cells.setdefault(r.env, {}).setdefault(col, []).append((f"{r.experiment}, {r.budget}", text))
    columns = sorted({c for v in cells.values() for c in v}, key=_column_order)

    def cell(entries: list[tuple[str, str]]) -> str:  # two shipped experiments of one kind: both, each named
        return entries[0][1] if len(entries) == 1 else "; ".join(f"{t} ({who})" for who, t in entries)

    table = pd.DataFrame([{"env": env, **{c: cell(v[c]) if c in v else "" for c in columns}}
                          for env, v in sorted(cells.items())])
    return table.to_markdown(index=False)


def _column_order(col: str) -> tuple[int, str]:
    deep = {"DQN": 0, "A2C": 1, "PPO": 2}
    if col in deep:
        return deep[col], col
    return 3 + next((i for i, f in enumerate(FAMILY_ORDER) if col.startswith(f)), len(FAMILY_ORDER)), col


def targets(df: pd.DataFrame, results: Path | None = None) -> list[str]:
    """The published benchmark's targets, one table line each: CartPole solved, each classic row beside RL Zoo's
    own code re-run here (RL Zoo's runs under `results`/zoo), each course world's best learner near the optimum."""
    rows = shipped(df)
    out = ["| target | ours | met? |", "|---|---|---|"]
    for name in ("cartpole_dqn", "cartpole_a2c", "cartpole_ppo"):
        r = rows[rows["experiment"] == name]
        if r.empty:
            out.append(f"| CartPole-v1 {name}: final eval >= 475 in >= 4 of 5 seeds | not run | no |")
            continue
        r = r.iloc[0]
        k = sum(s >= SOLVED for s in r["scores"])
        out.append(f"| CartPole-v1 {r['algo'].upper()}: final eval >= 475 in >= 4 of 5 seeds | {k} of {r['seeds']} "
                   f"seeds (IQM {r['iqm']:.1f} [{r['iqm_low']:.1f}, {r['iqm_high']:.1f}]) | "
                   f"{'yes' if k >= 4 and r['seeds'] >= 5 else 'no'} |")
    for name in REPORTED:
        out.append(zoo_target(rows, name, results))
    learners = rows[rows["family"].isin(["value-based", "policy-gradient", "tabular"])
                    & (rows["reference_kind"].fillna("").str.startswith("DP optimum"))]
    for env, g in learners.groupby("env", sort=True):
        best = g.sort_values("iqm", ascending=False).iloc[0]
        if best["reference"] > 0:
            frac = best["iqm"] / best["reference"]
            out.append(f"| {env}: best learner >= 99% of the DP optimum ({best['reference']:.4g}) | "
                       f"{best['experiment']} {best['iqm']:.4g} = {100 * frac:.2f}% | {'yes' if frac >= 0.99 else 'no'} |")
        else:  # a ratio to an optimum <= 0 says nothing (-0.97 / -0.96 > 1): the way from random to it instead
            frac = best["normalised_iqm"]
            out.append(f"| {env}: best learner >= 99% of the way from random to the DP optimum "
                       f"({best['reference']:.4g}) | {best['experiment']} {best['iqm']:.4g} = {100 * frac:.2f}% | "
                       f"{'yes' if frac >= 0.99 else 'no'} |")
    return out


def zoo_target(rows: pd.DataFrame, name: str, results: Path | None) -> str:
    """A classic row beside RL Zoo re-run here, on the seeds both sides have (the difference's CI says whether they
    can be told apart), with the figure RL Zoo's benchmark.md reports beside it."""
    reported, steps = REPORTED[name]
    env, algo = ("CartPole-v1" if name.startswith("cartpole") else "LunarLander-v3"), name.split("_")[1].upper()
    where = "LunarLander-v2, " if env.startswith("Lunar") else ""
    target = f"{env} {algo} ({steps:,} steps) beside RL Zoo's own code re-run here"
    r = rows[rows["experiment"] == name]
    if r.empty:
        return f"| {target} | not run | - |"
    r = r.iloc[0]
    ours = dict(zip(r["run_seeds"], r["scores"], strict=True))
    zoo = zoo_scores(results, name) if results is not None else {}
    side = ("inside our CI" if r["iqm_low"] <= reported <= r["iqm_high"]
            else "above our CI" if reported > r["iqm_high"] else "below our CI")
    said = (f"reported by RL Zoo ({where}1 seed): {reported:.1f}" if where else
            f"reported by RL Zoo (1 seed): {reported:g}") + f", {side}"
    c = compare(name, ours, zoo)
    if not c.seeds:
        return (f"| {target} | IQM ours {r['iqm']:.1f} [{r['iqm_low']:.1f}, {r['iqm_high']:.1f}], {r['seeds']} "
                f"seeds; RL Zoo not re-run here (python -m harness.perf zoo); {said} | - |")
    return (f"| {target}, seeds {seed_text(c.seeds)} | IQM ours {c.ours.text()}, RL Zoo {c.zoo.text()}; ours - RL Zoo "
            f"{c.difference_text}, Welch p {c.welch_text}; the same score on {c.same_text} seeds; {said} | "
            f"{c.verdict} |")


def suite_line(results: Path, suite: str = "full") -> str:
    path = Path(results) / "benchmarks" / f"{suite}.json"
    if not path.is_file():
        return f"(no record of suite `{suite}` under {path.parent})"
    r = json.loads(path.read_text())
    commits = sorted({j.get("commit") for j in r["jobs"] if j.get("commit")})
    compute = sum(j.get("wall_seconds") or 0.0 for j in r["jobs"])
    return (f"Suite `{suite}` ({len(r['jobs'])} runs: {r['trained']} trained in this invocation, "
            f"{r['already_complete']} already complete, {r['failed']} failed) took {duration(r['wall_seconds'])} "
            f"with {r['workers']} workers on {describe_machine(r['machine'])}; the runs' own wall times add up to "
            f"{duration(compute)} (from scratch, about that divided by the workers); command `{r['command']}`, "
            f"git {r['git']['commit'][:10]}{' (uncommitted changes)' if r['git'].get('dirty') else ''}"
            + (f"; runs made at commits {', '.join(c[:10] for c in commits)}" if commits else "") + ".")


def block(df: pd.DataFrame, results: Path, readme_dir: Path | None = None) -> str:
    lines = [START, "",
             "Shipped configurations only (each study file as it is; tuned ones are rows of the full leaderboard). "
             "Cell: IQM over 5 seeds (n= where not 5) of the final score [95% bootstrap CI] (normalised: random 0, "
             "reference 1; reference = DP optimum on the course worlds, else the env's reward threshold; on the "
             "course worlds the score is the policy's exact expected return).", "",
             summary_table(df), "", f"![CartPole-v1 learning curves]({_link(results, readme_dir)})", "",
             "Targets:", "", *targets(df, results), "", suite_line(results), "", zoo_line(results), "", END]
    return "\n".join(lines)


def _link(results: Path, readme_dir: Path | None) -> str:
    """The learning-curve picture's path as the README links it (relative to the README's folder)."""
    import os

    picture = Path(results) / "plots" / "curves_cartpole_v1.png"
    return Path(os.path.relpath(picture, readme_dir)).as_posix() if readme_dir is not None else picture.as_posix()


PATTERN = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)


def check_readme(readme: Path) -> None:
    try:
        text = Path(readme).read_text()
    except OSError as exc:
        raise UserError(f"--readme {readme}: {exc.strerror}") from None
    if not PATTERN.search(text):
        raise UserError(f"--readme {readme}: no {START} ... {END} block to fill")


def update_readme(readme: Path, df: pd.DataFrame, results: Path) -> None:
    check_readme(readme)
    readme_dir = Path(readme).resolve().parent
    write_text(readme, PATTERN.sub(lambda m: block(df, results, readme_dir), Path(readme).read_text()))
