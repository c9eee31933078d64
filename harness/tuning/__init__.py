"""The tuning room: Optuna studies over an experiment's [search] space, in one pass. `config` describes the study
and how it runs (read once); `worker` runs trials (`trial`) into the study's storage (`study`, `storage`);
`racing`, `validation` and `ablation` re-score configurations through one `scoring` stage; `pipeline` runs the
stages once into a `StudyResult`, from which `outputs` writes every file and `report` formats report.md."""
