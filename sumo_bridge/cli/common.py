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
        message += self._suggestion(message)
        raise UserError(f"{self.prog}: {message}; see {self.prog} --help")

    def _suggestion(self, message: str) -> str:
        """`` (did you mean ...?)`` for a mistyped command, choice or option."""
        import re

        from ..errors import did_you_mean, did_you_mean_all

        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            return did_you_mean(m.group(1), re.findall(r"'([^']*)'", m.group(2)) or m.group(2).split(", "))
        m = re.search(r"unrecognized arguments: (.*)", message)
        if m:
            words = [w.split("=", 1)[0] for w in m.group(1).split() if w.startswith("--")]
            return did_you_mean_all(words, sorted(_long_options(self)))
        return ""


def _long_options(parser) -> set[str]:
    """Every ``--option`` of a parser and of its sub-commands (argparse reports a mistyped option of a
    sub-command from the top parser)."""
    import argparse

    out = {o for o in parser._option_string_actions if o.startswith("--")}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _long_options(sub)
    return out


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
