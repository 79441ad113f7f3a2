"""Pieces of benchmarks/soak.py: the checks, the kill/restart phase and its station process."""
