"""python -m harness.leaderboard [--env ENV] [--min-seeds N]: results/leaderboard.{md,csv,html} + results/plots/*.png

One row per (env, experiment, configuration), sorted within each env by IQM; statistics as harness.board
describes; one learning-curve picture per env. Reads run folders only.
"""
from __future__ import annotations

import base64
import html
import re
import sys
from pathlib import Path

import pandas as pd

from harness import board
from harness.errors import ArgumentParser, UserError, cli
from harness.fileio import write_text
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness import course_plots, published
from harness.plots import aggregate_intervals, interval_plot, learning_curves, performance_profile

OVERALL = ""  # the pictures key of the across-envs section

COLUMNS = {"experiment": "experiment", "config": "config", "algo": "algo", "family": "family", "seeds": "seeds",
           "incomplete": "incomplete", "mean_std": "final return, mean ± std", "iqm_ci": "IQM [95% CI]",
           "normalised_iqm": "normalised IQM", "steps": "steps to reference (median; never)",
           "wall_s": "wall s (median)", "fps": "FPS (median)", "strength": "strength",
           "sample_efficiency": "sample eff.", "training_efficiency": "training eff.", "stability": "stability",
           "consistency": "consistency", "commits": "git commit(s)"}

DEFINITIONS = """\
**How to read it.** Each row is one configuration (experiment name + config-id, the hash of its resolved
hyperparameters) on one env; *seeds* counts complete runs only. Per seed, the score is the final evaluation of
the last policy; for envs with an exact model it is the policy's exact expected return (no sampling noise).
*IQM* is the interquartile mean over seeds (25% trimmed mean, rliable's definition) with a 95% percentile
bootstrap CI (scipy.stats.bootstrap, fixed seed). *Normalised*: random policy = 0, reference = 1, where the
reference is the DP optimum within the time limit when the env has a model, else the env's reward threshold.
*Steps to reference*: the first evaluation within 1% (of the random-to-reference gap) of the reference, median over
the seeds that got there; then how many seeds never did.
SLM Lab's metrics, on the evaluation curves with str_i = R_i - R_random at checkpoint i: *strength* = mean_i
str_i; *sample efficiency* = sum_i (str_i / t_i) / sum_i (1 / t_i) with t = env steps (SLM Lab's docstring; its code
divides by sum_i str_i instead, which is undefined for agents no better than random, so we follow the docstring);
*training efficiency* the same with t = gradient updates; *stability* = 1 - |sum_i min(str_{i+1} - str_i, 0) /
sum_i str_i|; *consistency* = 1 - 2 sum_i std_seeds(str_i) / sum_i mean_seeds(str_i). Means over seeds.
"""


def fmt(x, spec=".2f") -> str:
    return "" if x is None or (isinstance(x, float) and pd.isna(x)) else format(x, spec)


def display(df: pd.DataFrame) -> pd.DataFrame:
    out = pd.DataFrame({
        "experiment": df["experiment"], "config": df["config"], "algo": df["algo"], "family": df["family"],
        "seeds": df["seeds"], "incomplete": df["incomplete"],
        "mean_std": [f"{m:.2f} ± {s:.2f}" for m, s in zip(df["mean"], df["std"])],
        "iqm_ci": [f"{i:.2f} [{lo:.2f}, {hi:.2f}]" + ("*" if ex else "")
                   for i, lo, hi, ex in zip(df["iqm"], df["iqm_low"], df["iqm_high"], df["score_is_exact"])],
        "normalised_iqm": [fmt(v) for v in df["normalised_iqm"]],
        "steps": ["" if n is None or pd.isna(n) else f"{fmt(s, ',.0f') or '-'}; {int(n)}"
                  for s, n in zip(df["steps_to_reference"], df["never_reached"])],
        "wall_s": [fmt(v, ".1f") for v in df["wall_s"]], "fps": [fmt(v, ",.0f") for v in df["fps"]],
        **{k: [fmt(v, ".3g") for v in df[k]] for k in ("strength", "sample_efficiency", "training_efficiency",
                                                        "stability", "consistency")},
        "commits": df["commits"],
    })
    return out.rename(columns=COLUMNS)


def markdown(df: pd.DataFrame, pictures: dict[str, list[tuple[str, str]]]) -> str:
    lines = ["# Leaderboard", "", DEFINITIONS, "(* = exact expected return from the env's model)", ""]
    for env, rows in df.groupby("env", sort=True):
        ref = rows["reference"].dropna()
        refs = f"reference {ref.iloc[0]:.4g} ({rows['reference_kind'].dropna().iloc[0]})" if len(ref) else "no reference"
        rnd = rows["random"].dropna()
        lines += [f"## {env}", "", f"{refs}; random {rnd.iloc[0]:.4g}" if len(rnd) else refs, ""]
        lines += [display(rows).to_markdown(index=False), ""]
        lines += [f"![{caption}]({src})" for caption, src in pictures.get(env, [])] + [""]
    for title, table in aggregate_sections(df):
        lines += [f"## {title}", "", table.to_markdown(index=False), ""]
    lines += [f"![{caption}]({src})" for caption, src in pictures.get(OVERALL, [])]
    return "\n".join(lines) + "\n"


def aggregate_sections(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    by_algo, pairs = board.aggregate(df)
    out = []
    if not by_algo.empty:
        out.append(("Across envs: normalised IQM per algorithm (stratified bootstrap 95% CI)", by_algo.round(3)))
    if not pairs.empty:
        out.append(("Value-based against policy-gradient, per env (probability of improvement, 95% CI)",
                    pairs.round(3)))
    return out


def _img(caption: str, path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f"<img alt='{html.escape(caption, quote=True)}' src='data:image/png;base64,{data}'>"


SORT_SCRIPT = """
// click a column header to sort that table by it (numbers by their leading value); click again to reverse
document.querySelectorAll("table.board th").forEach((th, col) => th.addEventListener("click", () => {
  const body = th.closest("table").tBodies[0];
  const key = tr => { const t = tr.cells[col].textContent.trim(); const n = parseFloat(t.replace(/,/g, ""));
                      return isNaN(n) ? t : n; };
  const dir = th.dataset.dir === "asc" ? -1 : 1;
  th.closest("tr").querySelectorAll("th").forEach(h => delete h.dataset.dir);
  th.dataset.dir = dir === 1 ? "asc" : "desc";
  [...body.rows].sort((a, b) => { const x = key(a), y = key(b);
    return (typeof x === typeof y ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === "number" ? -1 : 1)) * dir; })
    .forEach(tr => body.appendChild(tr));
}));
"""


def _inline_markdown(text: str) -> str:
    """The DEFINITIONS paragraph's **bold** and *italic* as HTML (after escaping)."""
    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    return re.sub(r"\*(.+?)\*", r"<i>\1</i>", out)


def _anchor(label: str) -> str:
    return "env-" + re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-").lower()


def html_page(df: pd.DataFrame, pictures: dict[str, list[tuple[str, Path]]]) -> str:
    envs = sorted(df["env"].unique())
    sections = aggregate_sections(df)
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>Leaderboard</title><style>",
             "body{font-family:sans-serif;margin:2em;max-width:1500px}table{border-collapse:collapse;margin:1em 0;font-size:13px}",
             "td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}th{background:#eee}",
             "table.board th{cursor:pointer}th[data-dir=asc]::after{content:' \\25B2'}"
             "th[data-dir=desc]::after{content:' \\25BC'}",
             "td:first-child,th:first-child{text-align:left}img{max-width:900px;display:block;margin:0.5em 0}"
             "</style></head><body>",
             "<h1>Leaderboard</h1>", f"<p>{_inline_markdown(DEFINITIONS)}</p>",
             "<p>(* = exact expected return from the env's model; click a column header to sort.)</p>",
             "<p>Envs: " + " · ".join(f"<a href='#{_anchor(e)}'>{html.escape(e)}</a>" for e in envs)
             + (" · <a href='#across-envs'>across envs</a>" if sections else "") + "</p>"]
    for env, rows in df.groupby("env", sort=True):
        parts.append(f"<h2 id='{_anchor(env)}'>{html.escape(env)}</h2>")
        parts.append(display(rows).to_html(index=False, escape=True, classes="board"))
        parts += [_img(caption, path) for caption, path in pictures.get(env, [])]
    for i, (title, table) in enumerate(sections):
        parts += [f"<h2{' id=across-envs' if i == 0 else ''}>{html.escape(title)}</h2>",
                  table.to_html(index=False, escape=True, classes="board")]
    parts += [_img(caption, path) for caption, path in pictures.get(OVERALL, [])]
    parts += [f"<script>{SORT_SCRIPT}</script>", "</body></html>"]
    return "\n".join(parts)


def env_pictures(label: str, rows: pd.DataFrame, gs: list, plots: Path) -> list[tuple[str, Path]]:
    """The pictures of one env's section: learning curves, final-score intervals, and for the course's worlds
    the learned policies beside the DP optimum (grid worlds) or the regret while learning (the bandit)."""
    slug = re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_").lower()
    ref = rows["reference"].dropna()
    out = [(f"learning curves on {label}", learning_curves(board.curves(gs), label, plots / f"curves_{slug}.png",
                                                          ref.iloc[0] if len(ref) else None)),
           (f"final scores on {label}", interval_plot(rows, label, plots / f"intervals_{slug}.png"))]
    exp = next(r.experiment for g in gs for r in g.runs)
    if course_plots.is_grid_world(exp.env_id, exp.env_kwargs):
        learned = {f"{g.name} [{g.config_id[:6]}]": [r.final["exact"]["greedy_actions"] for r in g.runs]
                   for g in gs if g.runs and all("greedy_actions" in r.final.get("exact", {}) for r in g.runs)}
        out.append((f"greedy policies on {label}", course_plots.grid_policies(
            exp.env_id, exp.env_kwargs, dict(sorted(learned.items())[:8]), label, plots / f"policies_{slug}.png")))
    regret = course_plots.regret_curves(gs)
    if regret:
        ex = next((r.final["exact"] for g in gs for r in g.runs if r.final.get("exact")), None)
        per_pull = (ex["optimal_return"] - ex["random_return"]) / ex["horizon"] if ex else None
        out.append((f"regret while learning on {label}", course_plots.bandit_regret(
            regret, per_pull, label, plots / f"regret_{slug}.png")))
    return out


def overall_pictures(df: pd.DataFrame, plots: Path) -> list[tuple[str, Path]]:
    by_algo, _ = board.aggregate(df)
    out = []
    if not by_algo.empty:
        out.append(("normalised IQM per algorithm across envs",
                    aggregate_intervals(by_algo, plots / "aggregate_intervals.png")))
    scores = board.normalised_by_algo(df)
    if scores:
        out.append(("performance profile across envs", performance_profile(scores, plots / "performance_profile.png")))
    return out


def build(results: Path, env: str | None = None, min_seeds: int = 1, warn=print) -> dict[str, Path]:
    df = board.table(results, env=env, min_seeds=min_seeds, warn=warn)
    groups = board.collect(results, warn=lambda m: None)
    plots = results / "plots"
    pictures: dict[str, list[tuple[str, Path]]] = {}
    for label, rows in df.groupby("env", sort=True):
        keep = {(r.experiment, r.config) for r in rows.itertuples()}
        gs = [g for g in groups.values() if g.env == label and (g.name, g.config_id) in keep]
        pictures[label] = env_pictures(label, rows, gs, plots)
    pictures[OVERALL] = overall_pictures(df, plots)
    out = {"md": results / "leaderboard.md", "csv": results / "leaderboard.csv", "html": results / "leaderboard.html"}
    write_text(out["md"], markdown(df, {k: [(c, str(p.relative_to(results))) for c, p in v]
                                        for k, v in pictures.items()}))
    write_text(out["csv"], df.drop(columns=["normalised_scores", "scores"]).to_csv(index=False))
    write_text(out["html"], html_page(df, pictures))
    return out


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.leaderboard", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", help="only this env (an env id, or its label with kwargs)")
    p.add_argument("--min-seeds", type=int, default=1, help="leave out rows with fewer complete seeds")
    p.add_argument("--results", metavar="DIR", help=f"results root (default: ${RESULTS_ENV_VAR} or results/)")
    p.add_argument("--readme", metavar="FILE", help="also fill FILE's <!-- published:start/end --> block with the "
                                                   "summary table, the benchmark targets and the suite's record")
    args = p.parse_args(argv)
    if args.min_seeds < 1:
        raise UserError(f"--min-seeds must be >= 1, got {args.min_seeds}")
    results = results_dir(args.results)
    if args.readme:
        published.check_readme(Path(args.readme))  # before anything is written
    out = build(results, args.env, args.min_seeds, warn=lambda m: print(f"warning: {m}", file=sys.stderr))
    if args.readme:
        published.update_readme(Path(args.readme), board.table(results, env=args.env, min_seeds=args.min_seeds,
                                                               warn=lambda m: None), results)
        out["readme"] = Path(args.readme)
    print(out["md"].read_text())
    print(f"written: {', '.join(str(p) for p in out.values())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
