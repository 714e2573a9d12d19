"""Evaluation helpers for tests and benchmarks (synthetic gestures, tracking scores, baselines); no process imports them."""
