"""``lateral-study controllers``: every control law with its gains: unit, default per configuration, meaning."""

from __future__ import annotations

from ..errors import UserError


def add_arguments(p) -> None:
    p.add_argument("name", nargs="?", help="one law only")


def command(a) -> int:
    """Every law with its gains: name, unit, default per configuration, meaning."""
    from controllers.gaindoc import gain_docs
    from controllers.registry import CONTROLLERS

    from ..sim.scenario import CONFIGS

    names = [a.name] if a.name else list(CONTROLLERS)
    if a.name and a.name not in CONTROLLERS:
        raise UserError(f"unknown controller {a.name!r}; known: {', '.join(CONTROLLERS)}")
    configs = list(CONFIGS)
    for n in names:
        spec = CONTROLLERS[n]
        print(f"{n}: {spec.summary}" + ("" if spec.in_paper else "  [not in the paper]"))
        docs = gain_docs(spec, configs)
        w = max(len(d.name) for d in docs)
        wu = max(len(d.unit) for d in docs)
        print(f"  {'gain':<{w}}  {'unit':<{wu}}  " + "  ".join(f"{c:>10}" for c in configs) + "  meaning")
        for d in docs:
            vals = "  ".join(f"{d.defaults[c]:>10g}" for c in configs)
            print(f"  {d.name:<{w}}  {d.unit:<{wu}}  {vals}  {d.meaning or '-'}")
        print()
    print("override with --gain NAME=VALUE (repeatable), a [scenario.gains] table, or gains.NAME in a study's [sweep]")
    return 0
