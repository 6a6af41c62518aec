"""Lateral controllers: pure numerics (numba), never SUMO."""

from vehiclemodel import jitcache as _jitcache

_jitcache.configure_numba()  # before any @njit(cache=True) below: the cache is keyed on the sources
