"""Pieces of benchmarks/truth_run.py: the rule's predicted risks, the run's records against the
truth, the printed figures."""
