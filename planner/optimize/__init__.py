"""Pose optimizers (seed 000 eq. (31) NLP, seed 001 GA, MVP, the shipped default) and the problem they share."""
