"""Runs: command-line plumbing, checkpoints, sweeps and the `processes` launcher."""
