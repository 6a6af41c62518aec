"""``lateral-study warmup``: compile the simulation kernel and the other compiled code into the user cache."""

from __future__ import annotations


def add_parser(sub) -> None:
    w = sub.add_parser("warmup", help="compile the simulation kernel (every controller law) and the other "
                                      "compiled code once, into the user cache; later runs compile nothing")
    w.set_defaults(func=command)


def command(a) -> int:
    from ..sim.warmup import warm_up

    warm_up()
    return 0
