"""What every room of the harness shares: errors a user can cause, the command-line conventions, where files live,
atomic writes and dotted keys."""
