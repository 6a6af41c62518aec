"""Lateral controllers: pure numerics (numba), never SUMO."""
