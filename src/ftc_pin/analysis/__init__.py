"""Judging a run: metrics on sampled signals, feasibility of a fault, statistics.

Figures are in :mod:`ftc_pin.plots`.
"""
