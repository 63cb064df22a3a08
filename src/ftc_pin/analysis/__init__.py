"""Judging a run: metrics on sampled signals, and the figures."""
