"""Judging a run: metrics on sampled signals, feasibility of a fault, statistics, figures."""
