"""The published results agree with each other: every published run is a configuration the published suite makes
(a study file's, or a committed best.toml's through the suite's `params`), made from a clean tree; the committed
study reports link only files that are there
(an uncommitted file, such as the interactive plots.html, is named in backticks with how to make it, not linked),
and a study whose journal is committed makes its committed report again, word for word."""
import json
import re
import shutil

import pytest
from conftest import ROOT, run_here

from harness.experiment import suites

PUBLISHED = ROOT / "results" / "published"


def published_configurations() -> set[tuple[str, str]]:
    return {(exp.name, exp.config_id()) for exp in suites.experiments(suites.load_suite("full"))}


def test_every_published_run_is_a_configuration_the_full_suite_makes():
    allowed = published_configurations()
    runs = {(p.parent.name, p.name) for p in (PUBLISHED / "runs").glob("*/*") if p.is_dir()}
    assert runs, "no published runs"
    assert sorted(runs - allowed) == [], "published runs no study file or committed best.toml describes"
    assert sorted(allowed - runs) == [], "configurations of the full suite without published runs"


def test_the_tuned_row_is_the_committed_studys_pick():
    from harness.experiment import build_experiment

    best = PUBLISHED / "studies" / "cartpole_dqn" / "best.toml"
    exp = build_experiment("cartpole_dqn", params_file=best)
    assert (PUBLISHED / "runs" / "cartpole_dqn" / exp.config_id()).is_dir()


def test_no_published_run_comes_from_a_dirty_tree():
    dirty = sorted(str(m.parent.relative_to(PUBLISHED)) for m in (PUBLISHED / "runs").glob("*/*/seed_*/meta.json")
                   if json.loads(m.read_text()).get("git", {}).get("dirty"))
    assert dirty == []


def test_committed_study_reports_link_only_files_that_are_there():
    missing = []
    for report in sorted((PUBLISHED / "studies").glob("*/report.md")):
        text = report.read_text()
        for target in re.findall(r"\]\(([^)\s#]+)[^)]*\)", text):  # links and pictures
            if re.match(r"^[a-z]+://", target) or target.startswith(("results/", "/")):
                continue
            if not (report.parent / target).exists():
                missing.append(f"{report.relative_to(PUBLISHED)}: {target}")
    assert missing == []


@pytest.mark.slow
@pytest.mark.parametrize("study", sorted(p.parent.name for p in (PUBLISHED / "studies").glob("*/journal.log")))
def test_a_committed_study_report_is_what_its_committed_journal_makes(study, tmp_path, monkeypatch, capsys):
    # `harness.tune NAME --report` on a copy: the same report.md, word for word, from the journal and the stages'
    # files; it fails once the study file no longer describes the committed study (then re-run it with --published)
    results = tmp_path / "results"
    copy = results / "studies" / study
    shutil.copytree(PUBLISHED / "studies" / study, copy, ignore=shutil.ignore_patterns("report.md", "*.png"))
    monkeypatch.chdir(ROOT)
    res = run_here("harness.tune", study, "--report", "--results", str(results), monkeypatch=monkeypatch,
                   capsys=capsys)
    assert res.returncode == 0, res.stderr
    made = (copy / "report.md").read_text().replace(str(copy), f"results/published/studies/{study}")
    assert made == (PUBLISHED / "studies" / study / "report.md").read_text()
    assert sorted(p.name for p in copy.glob("*.png")) == sorted(p.name for p in (PUBLISHED / "studies" / study).glob("*.png"))


def test_a_committed_study_without_its_journal_points_at_its_report(monkeypatch, capsys):
    no_journal = sorted(p.parent.name for p in (PUBLISHED / "studies").glob("*/report.md")
                        if not (p.parent / "journal.log").exists())
    assert no_journal  # the two PPO studies, published before journals were
    before = sorted((PUBLISHED / "studies" / no_journal[0]).iterdir())
    res = run_here("harness.tune", no_journal[0], "--report", "--published", monkeypatch=monkeypatch, capsys=capsys)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "its journal is not in this folder" in res.stderr and f"{no_journal[0]}/report.md" in res.stderr
    assert sorted((PUBLISHED / "studies" / no_journal[0]).iterdir()) == before  # no empty journal left behind
