"""Synthesis: the coupled Riccati recursion, stationary law, estimator, Theorem 3, baselines."""
