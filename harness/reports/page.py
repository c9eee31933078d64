"""The leaderboard as files: leaderboard.md (tables and pictures), leaderboard.csv (the rows) and leaderboard.html
(one self-contained page: sortable tables, pictures as data URIs). Made from one Board; reads nothing else."""
from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import pandas as pd

from harness.common.fileio import write_text
from harness.reports.aggregate import Aggregates, aggregates
from harness.reports.pictures import env_pictures, overall_pictures
from harness.reports.rows import Board, shipped

OVERALL = ""
"""The pictures key of the across-envs section."""

COLUMNS = {"experiment": "experiment", "config": "config", "configuration": "configuration (against the study file)",
           "algo": "algo", "family": "family", "budget": "budget", "seeds": "seeds",
           "incomplete": "incomplete", "mean_std": "score, mean ± std", "iqm_ci": "IQM [95% CI]",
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
sum_i str_i|; *consistency* = 1 - 2 sum_i std_seeds(str_i) / sum_i mean_seeds(str_i). Means over the seeds where
each is defined, and blank where it is not: none but strength for a row whose strength is not above 0 (no better
than random on average: no learning to be efficient at or stable in), and per seed the efficiencies need a mean
strength above 0, stability and consistency a positive sum of strength (their denominators; a negative one flips
their sign and breaks their range).
"""


def fmt(x: object, spec: str = ".2f") -> str:
    return "" if x is None or (isinstance(x, float) and pd.isna(x)) else format(x, spec)


def display(df: pd.DataFrame) -> pd.DataFrame:
    out = pd.DataFrame({
        "experiment": df["experiment"], "config": df["config"], "configuration": df["configuration"],
        "algo": df["algo"], "family": df["family"], "budget": df["budget"],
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


def markdown(df: pd.DataFrame, agg: Aggregates, pictures: dict[str, list[tuple[str, str]]]) -> str:
    """leaderboard.md: per env its rows and pictures, then the across-env tables."""
    lines = ["# Leaderboard", "", DEFINITIONS, "(* = exact expected return from the env's model)", ""]
    for env, rows in df.groupby("env", sort=True):
        ref = rows["reference"].dropna()
        refs = f"reference {ref.iloc[0]:.4g} ({rows['reference_kind'].dropna().iloc[0]})" if len(ref) else "no reference"
        rnd = rows["random"].dropna()
        lines += [f"## {env}", "", f"{refs}; random {rnd.iloc[0]:.4g}" if len(rnd) else refs, ""]
        lines += [display(rows).to_markdown(index=False), ""]
        lines += [f"![{caption}]({src})" for caption, src in pictures.get(env, [])] + [""]
    sections = aggregate_sections(agg)
    for title, table in sections:
        lines += [f"## {title}", "", table.to_markdown(index=False), ""]
    if not sections:
        lines += ["## Across envs", "", NO_AGGREGATES, ""]
    lines += [f"![{caption}]({src})" for caption, src in pictures.get(OVERALL, [])]
    return "\n".join(lines) + "\n"


NO_AGGREGATES = ("No across-env tables: they pool the shipped configuration of each experiment only (the study "
                 "file as it is), and none of these runs has one; tuned and overridden configurations are rows above.")


def aggregate_sections(agg: Aggregates) -> list[tuple[str, pd.DataFrame]]:
    by_algo, pairs = agg.by_algo, agg.pairs
    out = []
    if not by_algo.empty:
        out.append(("Across envs: normalised IQM per algorithm (stratified bootstrap 95% CI; shipped "
                    "configurations only)", by_algo.round(3)))
    if not pairs.empty:
        out.append(("Value-based against policy-gradient, per env (probability of improvement, 95% CI; shipped "
                    "configurations only)", pairs.round(3)))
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


def html_page(df: pd.DataFrame, agg: Aggregates, pictures: dict[str, list[tuple[str, Path]]]) -> str:
    """leaderboard.html: the same as the markdown, one self-contained file (pictures as data URIs), sortable."""
    envs = sorted(df["env"].unique())
    sections = aggregate_sections(agg)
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
    if not sections:
        parts += ["<h2>Across envs</h2>", f"<p>{html.escape(NO_AGGREGATES)}</p>"]
    parts += [_img(caption, path) for caption, path in pictures.get(OVERALL, [])]
    parts += [f"<script>{SORT_SCRIPT}</script>", "</body></html>"]
    return "\n".join(parts)


def write_leaderboard(board: Board, results: Path) -> dict[str, Path]:
    """leaderboard.{md,csv,html} and every picture, from one Board; the aggregates computed once."""
    agg = aggregates(shipped(board.df))  # shipped configurations only: tuned ones are rows, never pooled
    plots = results / "plots"
    pictures: dict[str, list[tuple[str, Path]]] = {}
    for label, rows in board.df.groupby("env", sort=True):
        pictures[str(label)] = env_pictures(str(label), rows, board.groups_of(str(label)), plots)
    pictures[OVERALL] = overall_pictures(agg, plots)
    out = {"md": results / "leaderboard.md", "csv": results / "leaderboard.csv", "html": results / "leaderboard.html"}
    write_text(out["md"], markdown(board.df, agg, {k: [(c, str(p.relative_to(results))) for c, p in v]
                                                   for k, v in pictures.items()}))
    write_text(out["csv"], board.df.drop(columns=["normalised_scores", "scores", "run_seeds"]).to_csv(index=False))
    write_text(out["html"], html_page(board.df, agg, pictures))
    return out
