"""The explicit registry of lateral controllers: one line per law, no import-time magic.

Adding a controller: write one module with a frozen gains dataclass, a numba ``step`` with the signature
of :mod:`controllers.base`, an ``init_memory`` function and a ``SPEC``; then add one line below.
"""

from __future__ import annotations

from . import lqr, pure_pursuit, smc_classic, smc_dob_fuzzy, smc_supertwisting, stanley
from .base import ControllerSpec

CONTROLLERS: dict[str, ControllerSpec] = {
    smc_classic.SPEC.name: smc_classic.SPEC,
    smc_classic.SPEC_SAT.name: smc_classic.SPEC_SAT,
    smc_supertwisting.SPEC.name: smc_supertwisting.SPEC,
    smc_dob_fuzzy.SPEC_ASMC.name: smc_dob_fuzzy.SPEC_ASMC,
    smc_dob_fuzzy.SPEC_AFSMC.name: smc_dob_fuzzy.SPEC_AFSMC,
    # baselines, not in the paper
    stanley.SPEC.name: stanley.SPEC,
    pure_pursuit.SPEC.name: pure_pursuit.SPEC,
    lqr.SPEC.name: lqr.SPEC,
}


def get(name: str) -> ControllerSpec:
    """Look a controller up by name; an unknown name raises ``KeyError`` listing the known ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
