"""Benchmarks behind ``tirenet bench ...`` (results recorded in BENCHMARKS.md)."""
