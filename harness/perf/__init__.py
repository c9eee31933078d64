"""Performance figures (`harness.perf`): the sections it measures, the probes it times in fresh processes, the
plain-SB3 script the harness is measured against, and a throwaway PostgreSQL cluster on loopback (for the storage
section and the scale-out tests). Nothing here is on the training path."""
