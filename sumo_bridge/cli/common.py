"""What the commands share: the parser with the CLI's error convention, and the option groups every
command that writes or runs many things takes (output folder and ``--overwrite``, workers, ``--resume``,
progress, plots), each defined once with its check."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..package_data import OUT_ROOT, default_out


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's error convention: one ``error:`` line, exit code 2 (no usage dump)."""

    def error(self, message):
        if "expected one argument" in message:
            message += " (write a negative number as --option=-1)"
        raise UserError(f"{self.prog}: {message}; see {self.prog} --help")


def add_out(p, default: str, note: str = "", what: str = "output folder",
            overwrite: str | None = "write into a non-empty output folder") -> None:
    """``--out`` (default ``./lateral-study-out/<default>``) and, unless ``overwrite`` is None, ``--overwrite``
    with that help."""
    p.add_argument("--out", type=Path, help=f"{what} (default ./{OUT_ROOT}/{default}{'; ' + note if note else ''})")
    if overwrite is not None:
        p.add_argument("--overwrite", action="store_true", help=overwrite)


def out_path(a, *default: str) -> Path:
    """The ``--out`` of the command, or its default folder ``./lateral-study-out/<default...>``."""
    return Path(a.out) if a.out else default_out(*default)


def add_pool(p, resume: str | None = None, quiet: str = "no progress bar") -> None:
    """``--workers`` (checked by :func:`check_common`), ``--resume`` with its help (unless None) and
    ``--quiet``: the options of a command that runs many things on the worker pool."""
    p.add_argument("--workers", type=int, help="worker processes (default: the number of CPUs)")
    if resume is not None:
        p.add_argument("--resume", action="store_true", help=resume)
    add_quiet(p, quiet)


def add_quiet(p, help: str = "no progress bar") -> None:
    p.add_argument("--quiet", action="store_true", help=help)


def add_no_plot(p, help: str) -> None:
    p.add_argument("--no-plot", action="store_true", help=help)


def check_common(a) -> None:
    """The checks of the shared options, before a command runs."""
    workers = getattr(a, "workers", None)
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
