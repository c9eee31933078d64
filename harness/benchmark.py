"""python -m harness.benchmark SUITE [--seeds 0-4] [--workers N | --cluster tcp://HOST:8786] | --list

Run a suite (studies/suites/SUITE.toml): every (experiment, seed) as its own process, --workers at a time (or as
one task each on a Dask cluster, the run folders brought home), complete runs skipped (an interrupted benchmark
resumes where it stopped), a failed run recorded with its error while the others go on; then build the
leaderboard. The suite's record (machine, commit, wall time, every job and who ran it) goes to
<results>/benchmarks/SUITE.json.
"""
from __future__ import annotations

from harness.common.cli import ArgumentParser, add_results_flags, cli, command_line, default_workers
from harness.common.cli import console as make_console
from harness.common.errors import UserError
from harness.common.paths import results_dir


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.benchmark", description=__doc__.split("\n\n")[1])
    p.add_argument("suite", nargs="?", help="suite name (see --list)")
    p.add_argument("--list", action="store_true", help="list the suites and exit")
    p.add_argument("--seeds", default=None,
                   help="seeds for every experiment, replacing the suite's and its entries' own (default: theirs, else "
                        "0-4), e.g. 0-4 or 0,3,7")
    p.add_argument("--workers", type=int, default=None,
                   help=f"runs at a time, one process each (default: the number of cores, {default_workers()})")
    add_results_flags(p, "where the runs go")
    p.add_argument("--force", action="store_true", help="retrain runs that are already complete")
    p.add_argument("--tensorboard", action="store_true",
                   help="also write TensorBoard logs into each run folder (tensorboard --logdir results/runs)")
    p.add_argument("--no-leaderboard", action="store_true", help="do not build the leaderboard at the end")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="run on the Dask scheduler at ADDRESS (tcp://HOST:8786; default $HARNESS_DASK_SCHEDULER, "
                        "else this machine's pool); needs pip install -e '.[cluster]'")
    p.add_argument("--cluster-security", default=None, metavar="FILE",
                   help="TOML file of TLS settings for a tls:// scheduler (default $HARNESS_DASK_SECURITY; see "
                        "docs/scaling-out.md)")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from harness.experiment import suites
    from harness.experiment.seeds import parse_seeds

    console = make_console()
    if args.list:
        from harness.benchmarks.runner import list_table

        console.print(list_table())
        return 0
    # the suite's name and the flags first: a mistake there is refused before torch is imported
    if not args.suite:
        raise UserError(f"name a suite ({', '.join(suites.suite_names())}) or use --list")
    suites.suite_file(args.suite)
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None  # None: the suite's own (and its entries')
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    if not args.cluster:  # its runs go through this machine's pool
        from harness.common.processes import start_early

        start_early()
    from harness.benchmarks.runner import afterwards, open_pool, run_suite

    suite = suites.load_suite(args.suite)
    results = results_dir(args.results, args.published)
    if suite.results:
        results = results / suite.results
    client, address, workers = open_pool(args.cluster, args.cluster_security, args.workers, console)
    try:
        record = run_suite(suite, seeds, results, workers=workers, force=args.force, tensorboard=args.tensorboard,
                           command=command_line("harness.benchmark", argv), console=console, cluster=client,
                           address=address)
    finally:
        if client is not None:
            client.close(timeout=2)
    afterwards(suite, results, record, console, leaderboard=not args.no_leaderboard)
    return 0 if record["failed"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
