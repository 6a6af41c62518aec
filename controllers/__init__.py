"""Lateral controllers: pure numerics (numba), never SUMO."""

import lateral_cache as _lateral_cache

_lateral_cache.configure_numba()  # before any @njit(cache=True) below: the cache is keyed on the sources
