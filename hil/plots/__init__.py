"""Plots of runs and of stick-slip maps (matplotlib, Agg)."""
