"""RL benchmark harness: experiments from `studies/*.toml`, trained by SB3, recorded as run folders in `results/`."""
