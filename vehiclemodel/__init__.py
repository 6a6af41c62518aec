"""Vehicle plant, tyres, reference path and integrators: pure numerics, never SUMO."""

from . import jitcache as _jitcache

_jitcache.configure_numba()  # before any @njit(cache=True) below: the cache is keyed on the sources
