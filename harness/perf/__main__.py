"""python -m harness.perf [SECTION ...]: the performance figures (harness.perf.command)."""
from harness.perf.command import main

raise SystemExit(main())
