"""``lateral-study examples``: the shipped example scenario(s) and study specs; with NAME, print one."""

from __future__ import annotations

from ..errors import UserError


def add_arguments(p) -> None:
    p.add_argument("name", nargs="?", help="print this file (e.g. `lateral-study examples example > my.toml`)")


def command(a) -> int:
    """The shipped example scenarios and study specs; with a name, print that file."""
    from ..package_data import shipped

    files = {**shipped("scenarios"), **shipped("studies")}
    if a.name:
        if a.name not in files:
            raise UserError(f"no shipped example {a.name!r}; shipped: {', '.join(files) or '(none)'}")
        print(files[a.name].read_text(), end="")
        return 0
    for kind, use in (("scenarios", "lateral-study run --scenario NAME"),
                      ("studies", "lateral-study batch NAME; a spec with [tune]: tune or fair NAME")):
        print(f"{kind} ({use}; `lateral-study examples NAME > my.toml` copies one):")
        for name, path in shipped(kind).items():
            first = next((ln.lstrip("# ").strip() for ln in path.read_text().splitlines() if ln.startswith("#")), "")
            print(f"  {name:<20} {first}")
    return 0
