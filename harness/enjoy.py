"""python -m harness.enjoy NAME [--seed K] [--config ID] [--episodes N] [--record FILE.gif]

Load a trained run's model and play it: in a window where a display exists, as text for the course envs,
or recorded to a GIF (rgb_array frames). Prints each episode's return.
"""
from __future__ import annotations

import sys
from pathlib import Path

from harness.common.cli import ArgumentParser, add_results_flags, cli
from harness.common.errors import UserError
from harness.common.paths import results_dir


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.enjoy", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name with trained runs")
    p.add_argument("--seed", type=int, default=0, help="which run (its training seed); default 0")
    p.add_argument("--config", help="config-id (prefix) when the experiment has several; default the study file's own, else the newest")
    p.add_argument("--episodes", type=int, default=3, help="episodes to play (default 3), episode i seeded i")
    p.add_argument("--record", type=Path, help="write the episodes to this GIF instead of showing them")
    add_results_flags(p, "where the run is")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from harness.training.replay import find_run, play

    if args.episodes < 1:
        raise UserError(f"--episodes must be >= 1, got {args.episodes}")
    if args.record is not None and args.record.suffix.lower() != ".gif":
        raise UserError(f"--record writes GIF files; got {args.record}")
    path = find_run(results_dir(args.results, args.published), args.name, args.seed, args.config)
    print(f"playing {path}", file=sys.stderr)
    returns = play(path, args.episodes, args.record)
    print(f"mean return {sum(returns) / len(returns):.2f} over {len(returns)} episodes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
