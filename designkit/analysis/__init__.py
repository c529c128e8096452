"""Analyses built on the simulator: Monte Carlo validation of the certified α₀ (Theorem 2)."""
