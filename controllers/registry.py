"""The explicit registry of lateral controllers: one line per law module, no import-time magic.

Adding a controller: write one module of this package with a frozen gains dataclass, a numba ``step``
with the signature of :mod:`controllers.base` and a ``SPEC`` (a module that holds several variants of one
law gives ``SPECS``, a tuple of them, instead); then add its module name to :data:`LAW_MODULES`. Nothing
else lists the laws: the kernel, the command line, batches and the tests read :data:`CONTROLLERS`.
"""

from __future__ import annotations

import importlib

from .base import ControllerSpec

LAW_MODULES: tuple[str, ...] = (
    "smc_classic",  # smc, smc-sat
    "smc_supertwisting",  # st-smc
    "smc_dob_fuzzy",  # asmc-dob, afsmc-dob
    # baselines, not in the paper
    "stanley",
    "pure_pursuit",
    "lqr",
)
"""The modules of this package that hold a law, in the order the laws are listed everywhere."""


def specs_of(module) -> tuple[ControllerSpec, ...]:
    """The laws a module registers: its ``SPECS`` tuple, else its one ``SPEC``."""
    specs = getattr(module, "SPECS", None)
    if specs is None:
        specs = (module.SPEC,)
    return tuple(specs)


def _collect(modules: tuple[str, ...]) -> dict[str, ControllerSpec]:
    out: dict[str, ControllerSpec] = {}
    for m in modules:
        for spec in specs_of(importlib.import_module(f"{__package__}.{m}")):
            if spec.name in out:
                raise ValueError(f"controller name {spec.name!r} of controllers.{m} is registered twice")
            out[spec.name] = spec
    return out


CONTROLLERS: dict[str, ControllerSpec] = _collect(LAW_MODULES)
"""Every registered law by name (``smc``, ``smc-sat``, ``st-smc``, ``asmc-dob``, ``afsmc-dob``, ``stanley``,
``pure-pursuit``, ``lqr``)."""


def get(name: str) -> ControllerSpec:
    """Look a controller up by name.

    Parameters
    ----------
    name : str
        The law's registry name (``ControllerSpec.name``, e.g. ``"st-smc"``).

    Returns
    -------
    ControllerSpec
        The law's registry entry.

    Raises
    ------
    KeyError
        For an unknown name; the message lists the known ones.
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
