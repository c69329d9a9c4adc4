"""Benchmarks: ``python -m benchmarks.bench_env`` (or ``hazard-search bench env``),
``bench_filters``, ``bench_information``."""
