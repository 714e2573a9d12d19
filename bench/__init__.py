"""Benchmarks: each ``bench_*.py`` prints a table and writes JSON to ``bench/results/`` (``./run-bench``)."""
