"""python -m harness.solve ENV_ID [--set kwarg=value ...] [--gamma G] [--format text|json|lecture]

Solve an env with an exact model (the course envs; gymnasium's FrozenLake-v1, CliffWalking, Taxi) by value
iteration: V*, Q*, the greedy optimal policy (as arrows for grid worlds) and the expected undiscounted return
from the start distribution within the env's time limit, for that policy and for the best possible one.

    --format lecture                 Q* as lecture notes 000 print it for the rooms: only moves through a door,
                                     scaled so the largest is 100 (Q(1,5) = 100, Q(3,1) = 80)
    --living-rewards 0,-0.04,-0.5,-2 --plot FILE.png
                                     lecture notes 002's figure: the grid world's optimal policy per living reward
"""
from __future__ import annotations

import json
import math
import sys
from typing import Any

from harness.common.cli import ArgumentParser, cli
from harness.common.errors import UserError


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.solve", description=__doc__.split("\n\n")[1])
    p.add_argument("env_id", help="e.g. course/GridWorld-v0, course/Rooms-v0, FrozenLake-v1")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KWARG=VALUE",
                   help="env constructor kwarg (TOML/JSON literal), repeatable, e.g. --set layout=six_state")
    p.add_argument("--gamma", type=float, default=None, help="discount (default: the env's own, else 0.99)")
    p.add_argument("--format", choices=("text", "json", "lecture"), default="text",
                   help="lecture: Q* over the moves the env allows, scaled to a maximum of 100 (the rooms)")
    p.add_argument("--living-rewards", default=None, metavar="R1,R2,...",
                   help="draw the optimal policy for each living reward (grid worlds) into --plot")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="where --living-rewards draws its figure")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    import gymnasium as gym

    from harness.course.solution import format_text, solve
    from harness.experiment.envs import check_env_id
    from harness.experiment.overrides import parse_sets, repeated_sets

    check_env_id(args.env_id)
    kwargs = dict(parse_sets(args.sets))
    for note in repeated_sets(args.sets):  # on stderr: --format json's stdout is the answer alone
        print(note, file=sys.stderr)
    try:
        env = gym.make(args.env_id, **kwargs)
    except (TypeError, ValueError) as exc:
        raise UserError(f"cannot make {args.env_id} with {kwargs}: {exc}") from None
    if args.gamma is not None and not math.isfinite(args.gamma):
        raise UserError("--gamma must be a finite number")
    if args.living_rewards is not None:
        return _living_rewards(args, kwargs, env)
    result = solve(env, args.gamma)
    if args.format == "lecture":
        print(lecture_table(env, result))
        return 0
    if args.format == "json":
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_text(env, result))
    return 0


def lecture_table(env: Any, result: dict) -> str:
    """Q* over the moves with a door (the rooms' R >= 0), scaled so the largest value is 100, other moves "-":
    the normalised Q matrix lecture notes 000 ends its worked example with."""
    import numpy as np

    u = env.unwrapped
    R = getattr(u, "R", None)
    if R is None:
        raise UserError(f"--format lecture is for the rooms (an env with a reward matrix R); {env.spec.id} has none")
    Q = np.array([list(row.values()) for row in result["Q"].values()], dtype=float)  # states x actions, in order
    top = float(Q.max())
    scale = 100.0 / top if top > 0 else 1.0
    n = len(R)
    lines = [f"{env.spec.id}: Q* at gamma {result['gamma']:g}, moves through a door only, scaled by 100 / {top:g}",
             "", "state " + "".join(f"{a:>7}" for a in range(n))]
    for s in range(n):
        cells = [f"{Q[s, a] * scale:7.0f}" if R[s][a] >= 0 and s != u.goal else f"{'-':>7}" for a in range(n)]
        lines.append(f"{s:<5} " + "".join(cells) + ("   (the goal: the episode ends)" if s == u.goal else ""))
    return "\n".join(lines)


def _living_rewards(args: Any, kwargs: dict, env: Any) -> int:
    from pathlib import Path

    from harness.reports.course_plots import living_reward_policies

    if not hasattr(env.unwrapped, "living_reward"):
        raise UserError(f"--living-rewards is for grid worlds with a living reward; {args.env_id} has none")
    try:
        rewards = [float(x) for x in args.living_rewards.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"--living-rewards must be numbers separated by commas, got {args.living_rewards!r}") from None
    if not rewards or not all(math.isfinite(r) for r in rewards):
        raise UserError(f"--living-rewards must be finite numbers, got {args.living_rewards!r}")
    if not args.plot or not args.plot.endswith(".png"):
        raise UserError("--living-rewards needs --plot FILE.png")
    out = living_reward_policies(args.env_id, kwargs, rewards, Path(args.plot), args.gamma)
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
