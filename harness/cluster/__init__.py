"""Benchmark suites across machines on Dask distributed: `harness.benchmark SUITE --cluster tcp://HOST:8786`.

    connect.py   the scheduler's address and TLS settings (flags or environment), one clear line when unreachable
    task.py      what a worker runs: one run(experiment, seed) in a scratch folder, returned as its files
    dask_pool.py the client side: submit the jobs, bring each run folder home atomically, follow progress

Needs `pip install -e '.[cluster]'` on the client and on every worker machine; the local pool needs none of it.
"""
