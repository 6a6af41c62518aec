"""``lateral-study warmup``: compile the simulation kernel (every controller law) and the other compiled code
once, into the user cache; later runs compile nothing.
"""

from __future__ import annotations


def add_arguments(p) -> None:
    """No options."""


def command(a) -> int:
    from ..sim.warmup import warm_up

    warm_up()
    return 0
