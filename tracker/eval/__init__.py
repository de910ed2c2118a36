"""One-pass evaluation (OPE) of single-object trackers: metrics, runs and baselines."""
