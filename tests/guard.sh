#!/usr/bin/env bash
# usage: bash tests/guard.sh OUT: the refactor guard (a one-worker tiny study and cartpole_dqn study, --report on
# each, three training runs) into OUT; compare two OUTs numbers with diff. SRC=DIR runs another checkout (a worktree
# of the commit before), PY=python the interpreter.
set -euo pipefail
OUT=$1; cd "${SRC:-$(dirname "$0")/..}"; PY=${PY:-.venv/bin/python}
rm -rf "$OUT"; mkdir -p "$OUT/results"
export HARNESS_RESULTS="$OUT/results"
$PY - <<PYEOF
from pathlib import Path
from tests import pinned
import json
d = pinned.run_tiny_study(Path("$OUT/results"))
Path("$OUT/tiny.json").write_text(json.dumps(pinned.study_numbers(d), indent=1))
PYEOF
$PY -m harness.tune cartpole_dqn --workers 1 --trials 5 --timesteps 4000 --race 2 --race-seeds 2 --validation-seeds 0-2 > "$OUT/tune.log" 2>&1
$PY -m tests.pinned study "$OUT/results/studies/cartpole_dqn" > "$OUT/cartpole.json"
$PY -m harness.tune cartpole_dqn --workers 1 --trials 5 --timesteps 4000 --race 2 --race-seeds 2 --validation-seeds 0-2 --report > "$OUT/report.log" 2>&1
$PY -m tests.pinned study "$OUT/results/studies/cartpole_dqn" > "$OUT/cartpole_after_report.json"
$PY -m harness.tune "$OUT/results/../tiny_pinned.toml" --report > "$OUT/tiny_report.log" 2>&1
$PY -m tests.pinned study "$OUT/results/studies/tiny_pinned" > "$OUT/tiny_after_report.json"
$PY -m harness.train rooms_qlearning --seeds 0-1 > "$OUT/train1.log" 2>&1
$PY -m harness.train cartpole_dqn --timesteps 3000 --seeds 0 > "$OUT/train2.log" 2>&1
$PY -m harness.train cartpole_ppo --timesteps 2048 --seeds 0 > "$OUT/train3.log" 2>&1
for d in $(find "$OUT/results/runs" -name complete -printf '%h\n' | sort); do
  echo "== ${d#$OUT/results/}"; $PY -m tests.pinned run "$d"; done > "$OUT/runs.json"
echo done
