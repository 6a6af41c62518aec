"""``lateral-study``: the command line, one module per command.

Every user error is one line on stderr (``error: ...``) and exit code 2; a diverging run is a result
(``completed = false``), not an error. Every command writes under the current folder unless ``--out``
says otherwise (``./lateral-study-out/<command>/...``, :func:`sumo_bridge.package_data.default_out`), and
refuses an output folder that already holds something unless ``--overwrite`` (or, for ``batch``,
``--resume``) is given.

Each command is a module named like it, with ``add_arguments(parser)`` (its options, the shared groups of
:mod:`.common`, the scenario options of :mod:`.scenario_options`) and ``command(args) -> exit code``; its
docstring's first paragraph (after ``lateral-study NAME``:) is its one-line help, the rest its
description. The cli sits at the top
of ``sumo_bridge``: it may import every room, and nothing imports it.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..studies.pool import SINGLE_THREAD_BLAS

for _k, _v in SINGLE_THREAD_BLAS.items():  # before numpy loads: tiny matrices only (sumo_bridge/studies/pool.py)
    os.environ.setdefault(_k, _v)

from ..errors import UserError  # noqa: E402
from . import (animate, batch, bench, compare, controllers, examples, fair, map, networks, reproduce, run,  # noqa: E402
               table, tune, warmup)
from .common import Parser, check_common  # noqa: E402

COMMANDS = (run, bench, warmup, networks, batch, table, tune, fair, reproduce, compare, map, animate, controllers,
            examples)
"""The command modules, in the order ``--help`` lists them."""

DASH_VALUE_OPTIONS = ("--route",)
"""Options whose value may start with '-' (OpenStreetMap edge ids such as -26842749 do)."""


class _Version(argparse.Action):
    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        import platform
        from importlib import metadata

        def ver(name):
            try:
                return metadata.version(name)
            except metadata.PackageNotFoundError:
                return "not installed"

        import sumo_bridge

        print(f"lateral-study {sumo_bridge.__version__} (SUMO {ver('eclipse-sumo')}, Python "
              f"{platform.python_version()}; {Path(sumo_bridge.__file__).parent})")
        parser.exit(0)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="lateral-study",
               description="Lateral path-following control studies (SMC family, AFSMC-DOB) on SUMO networks "
                           "with real traffic.",
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action=_Version, help="print the version (and SUMO's, Python's) and exit")
    sub = p.add_subparsers(dest="cmd")
    for mod in COMMANDS:
        name = mod.__name__.rsplit(".", 1)[1]
        help_text, description = _help_of(mod)
        c = sub.add_parser(name, help=help_text, description=description)
        mod.add_arguments(c)
        c.set_defaults(func=mod.command)
    return p


def _help_of(mod) -> tuple[str, str | None]:
    """(one-line help, description or None) of a command, from its module's docstring."""
    first, _, rest = mod.__doc__.strip().partition("\n\n")
    first = " ".join(first.split()).split(": ", 1)[1].rstrip(".")
    return first, " ".join(rest.split()) or None


def option_strings(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string of a parser and of its sub-commands (``--duration``, ``-h``, ...)."""
    out = set()
    for action in parser._actions:
        out.update(action.option_strings)
        for sub in getattr(action, "choices", None) or {}:
            if isinstance(action.choices, dict) and isinstance(action.choices[sub], argparse.ArgumentParser):
                out |= option_strings(action.choices[sub])
    return out


def attach_dash_values(argv: list[str], options: set[str] | frozenset = frozenset()) -> list[str]:
    """``--route -a,b`` -> ``--route=-a,b``: argparse would take a value that starts with '-' for an
    option of its own. A value starting with '--' is attached too unless it is one of ``options``
    (OpenStreetMap ids of a reversed way start with '--': ``--route --26842749,-8008671``)."""
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else ""
        if tok in DASH_VALUE_OPTIONS and nxt.startswith("-") and nxt not in ("-h", "--help") \
                and nxt.split("=", 1)[0] not in options:
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _exit_now(code: int) -> None:
    """End the process at once with ``code``, after flushing the standard streams: a Ctrl-C should end the
    program promptly, and the interpreter's teardown of numba's loaded kernel alone takes 0.75 s (measured).
    Every result file is complete by now (written atomically and fsynced) and SUMO is closed."""
    import os

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    argv_given = argv
    parser = build_parser()
    argv = attach_dash_values(list(sys.argv[1:] if argv is None else argv), option_strings(parser))
    if not argv:
        argv = ["run"]
    try:
        a = parser.parse_args(argv)
        if not getattr(a, "func", None):
            parser.print_help()
            return 2
        check_common(a)
        return a.func(a)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        if argv_given is None:  # the program itself (not a caller's main([...])): end now
            _exit_now(130)
        return 130
    except BrokenPipeError:  # e.g. `lateral-study controllers | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
