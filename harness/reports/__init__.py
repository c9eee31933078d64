"""The reports room: everything that reads run folders and never trains. Leaderboard rows (`rows`: scores, IQM and
CIs, normalisation, SLM Lab's metrics via `slm_metrics`), across-env aggregates, statistics (scipy.stats
underneath), the leaderboard files (`page`), their pictures (`pictures`, `plots`, `course_plots`), the README's
published block (`readme_block`) and comparisons (`compare`). None of it trains; reading a study file to tell a
row's configuration from the study file's own validates that file against SB3, which imports torch (a few seconds)."""
