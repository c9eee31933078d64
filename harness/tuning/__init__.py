"""The tuning room: Optuna studies over an experiment's [search] space. Settings, storage (journal file or an RDB
with heartbeat), the study and its workers, one trial (seeds in lock-step through the one pool, pruned together),
the search space, the objective, validation on fresh seeds, and the outputs (best.toml, trials.csv, report.md with
the claim of lecture notes 004, plots). `harness.tuning.workflow` is the whole of `harness.tune`."""
