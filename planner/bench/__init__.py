"""Batch benchmarks over suites of generated problems (being built; see issue #5)."""
