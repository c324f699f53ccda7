"""Experiments: scenarios, the closed loop and its judge, sweeps, tolerance studies, synthetic data."""
