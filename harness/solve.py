"""python -m harness.solve ENV_ID [--set kwarg=value ...] [--gamma G] [--format text|json]

Solve an env with an exact model (the course envs; gymnasium's FrozenLake-v1, CliffWalking, Taxi) by value
iteration: V*, Q*, the greedy optimal policy (as arrows for grid worlds) and the expected undiscounted return
from the start distribution within the env's time limit, for that policy and for the best possible one.
"""
from __future__ import annotations

import json
import math
import sys

from harness.common.cli import ArgumentParser, cli
from harness.common.errors import UserError


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.solve", description=__doc__.split("\n\n")[1])
    p.add_argument("env_id", help="e.g. course/GridWorld-v0, course/Rooms-v0, FrozenLake-v1")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KWARG=VALUE",
                   help="env constructor kwarg (TOML/JSON literal), repeatable, e.g. --set layout=six_state")
    p.add_argument("--gamma", type=float, default=None, help="discount (default: the env's own, else 0.99)")
    p.add_argument("--format", choices=("text", "json"), default="text")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    import gymnasium as gym

    from harness.course.solution import format_text, solve
    from harness.experiment.envs import check_env_id
    from harness.experiment.overrides import parse_set

    check_env_id(args.env_id)
    kwargs = dict(parse_set(s) for s in args.sets)
    try:
        env = gym.make(args.env_id, **kwargs)
    except (TypeError, ValueError) as exc:
        raise UserError(f"cannot make {args.env_id} with {kwargs}: {exc}") from None
    if args.gamma is not None and not math.isfinite(args.gamma):
        raise UserError("--gamma must be a finite number")
    result = solve(env, args.gamma)
    if args.format == "json":
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_text(env, result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
