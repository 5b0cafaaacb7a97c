"""Studies: scripts a researcher runs (benchmarks, sweeps, accuracy reports)."""
