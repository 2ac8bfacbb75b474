"""Rollouts, evaluation, training and the ``pendubot`` command line (SB3 and torch live here)."""
