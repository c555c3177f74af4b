"""Scenarios: one typed description of a run, and the built-in library."""
