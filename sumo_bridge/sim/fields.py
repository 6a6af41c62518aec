"""One declaration per Scenario field, and what is derived from it.

Each field of :class:`sumo_bridge.sim.scenario.Scenario` is declared once, in the dataclass, with
:func:`declare`: its default and a :class:`FieldSpec` (meaning, unit, range or choices, command-line flag).
Its type is the dataclass annotation (``float``, ``float | None``, ``int``, ``str``, ``bool``, ``tuple``
for a ``name = number`` table). From that one declaration come

- the per-field validation (:func:`check`: type, finiteness, range, choices; one UserError line naming
  the field and what is allowed) and the coercion of an integer spelling of a float field (``mu = 1``) to
  its float (:func:`coerce`), so that a Scenario, its JSON and its run id depend on values, not spellings;
- the type check of a study spec's values (:func:`toml_type_ok`, :func:`type_word`);
- the options of ``lateral-study run`` (``sumo_bridge/cli/scenario_options.py``);
- the field table of ``docs/scenario.md`` (:func:`field_table`; ``python -m sumo_bridge.sim.scenario_doc``
  prints the whole page, a test fails when the committed page is stale).

Rules that tie several fields together (mu against mu_profile, the control step dividing the SUMO step,
a lag needing a rate-limited actuator) stay explicit in ``scenario.cross_field_rules``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import typing
from dataclasses import dataclass
from typing import Callable

from ..errors import UserError
from .results import markdown_table

KINDS = (str, int, float, bool, tuple)
"""The field types a Scenario may have (``tuple``: a ``((name, number), ...)`` table)."""

_TYPE_WORDS = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
               tuple: "a table of name = number"}


@dataclass(frozen=True)
class FieldSpec:
    """What is declared about one Scenario field (besides its default and type, which the dataclass holds).

    ``gt`` / ``ge`` / ``le``: the value must be ``> gt``, ``>= ge``, ``<= le`` (numbers, always finite).
    ``choices``: the allowed names, or a function returning them (a registry read when it is needed).
    ``noun``: the error for another name reads "unknown <noun> 'x'; known: ..." instead of "<field> must be
    one of ...". ``default_text``: how the default reads where its value says little (``None``: "the
    configuration's"; ``""``: "the network's default route"). ``allowed``: the docs' "allowed" cell for
    choices read from a registry (which may grow). ``flag``: the command-line option (``--duration``), or
    how the field is given on the command line when one option sets several fields (``--noise e_y=STD``);
    "" for none (TOML and study specs only). The other attributes are filled in from the dataclass by
    :func:`resolve`.
    """

    help: str
    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None
    noun: str = ""
    default_text: str = ""
    allowed: str = ""
    flag: str = ""
    metavar: str = ""
    # from the dataclass (resolve)
    name: str = ""
    kind: type = object
    optional: bool = False  # None allowed (the annotation is ``X | None``)
    default: object = None

    def choice_names(self) -> tuple[str, ...] | None:
        c = self.choices
        return tuple(c()) if callable(c) else c


def declare(default, help: str, **spec) -> dataclasses.Field:
    """A dataclass field with its default and its :class:`FieldSpec` (``help`` and ``spec``'s keywords)."""
    return dataclasses.field(default=default, metadata={"spec": FieldSpec(help=help, **spec)})


def resolve(cls) -> dict[str, FieldSpec]:
    """{name: FieldSpec} of every field of the dataclass ``cls``, in declaration order, with name, kind,
    optional and default filled in from the dataclass."""
    hints = typing.get_type_hints(cls, vars(sys.modules[cls.__module__]))
    out = {}
    for f in dataclasses.fields(cls):
        if "spec" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no FieldSpec: declare it with declare(...)")
        args = typing.get_args(hints[f.name]) or (hints[f.name],)
        kinds = [a for a in args if a is not type(None)]
        if len(kinds) != 1 or kinds[0] not in KINDS:
            raise TypeError(f"{cls.__name__}.{f.name}: type {hints[f.name]} is not one of {KINDS}")
        out[f.name] = dataclasses.replace(f.metadata["spec"], name=f.name, kind=kinds[0],
                                          optional=type(None) in args, default=f.default)
    return out


def type_word(spec: FieldSpec) -> str:
    """``a number``, ``an integer``, ... : what a value of the field must be."""
    return _TYPE_WORDS[spec.kind]


def _is_kind(value, kind: type) -> bool:
    if kind is bool:
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind is float:
        return isinstance(value, (int, float))
    return isinstance(value, kind)


def toml_type_ok(spec: FieldSpec, value) -> bool:
    """Whether a value read from TOML (a study spec) has the field's type (a table: a TOML table)."""
    return isinstance(value, dict) if spec.kind is tuple else _is_kind(value, spec.kind)


def coerce(spec: FieldSpec, value):
    """The value with an integer spelling of a number made a float (``mu = 1`` -> 1.0) and a table's
    entries ``(str(name), float(number))`` pairs, sorted by name; anything else as it is (:func:`check`
    reports it)."""
    if spec.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind is tuple:
        return number_table(value, spec.name)
    return value


def number_table(g, table: str) -> tuple:
    """A ``name = number`` table (a mapping, or the ``((name, value), ...)`` tuple of a Scenario) as a
    sorted tuple of ``(name, float)``; UserError for anything else."""
    items = g.items() if isinstance(g, dict) else g
    try:
        items = [(k, v) for k, v in items]
    except (TypeError, ValueError):
        raise UserError(f"{table} must be a table of name = number, got {g!r}") from None
    for k, v in items:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UserError(f"{table}.{k} must be a number, got {v!r}")
    return tuple(sorted((str(k), float(v)) for k, v in items))


def _g(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def check_number(name: str, v, *, gt=None, ge=None, le=None, unit: str = "") -> None:
    """UserError unless ``v`` is a finite number within the bounds (the words every number check uses)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"{name} must be a number, got {v!r}")
    if not math.isfinite(v):
        raise UserError(f"{name} must be finite, got {v!r}")
    if gt is not None and not v > gt:
        raise UserError(f"{name} must be > {_g(gt)}, got {v!r}")
    if ge is not None and v < ge:
        raise UserError(f"{name} must be >= {_g(ge)}, got {v!r}")
    if le is not None and v > le:
        raise UserError(f"{name} must be <= {_g(le)}, got {v!r}")


def _int_range(spec: FieldSpec) -> str:
    if spec.le is None:
        return f">= {spec.ge}" if spec.ge is not None else ""
    return f"in {spec.ge}..{spec.le}"


def check(spec: FieldSpec, value) -> None:
    """UserError (one line naming the field and what it allows) unless ``value`` is valid for the field on
    its own."""
    if value is None and spec.optional:
        return
    name = spec.name
    if spec.kind is float:
        check_number(name, value, gt=spec.gt, ge=spec.ge, le=spec.le)
    elif spec.kind is int:
        lo, hi = spec.ge, spec.le
        if not _is_kind(value, int) or (lo is not None and value < lo) or (hi is not None and value > hi):
            rng = _int_range(spec)
            raise UserError(f"{name} must be an integer{' ' + rng if rng else ''}"
                            f"{f' ({spec.unit})' if spec.unit else ''}, got {value!r}")
    elif spec.kind is tuple:
        if not isinstance(value, tuple):
            raise UserError(f"{name} must be {type_word(spec)}, got {value!r}")
    elif not _is_kind(value, spec.kind):
        raise UserError(f"{name} must be {type_word(spec)}, got {value!r}")
    names = spec.choice_names()
    if names is not None and value not in names:
        if spec.noun:
            raise UserError(f"unknown {spec.noun} {value!r}; known: {', '.join(names)}")
        raise UserError(f"{name} must be one of {', '.join(names)}, got {value!r}")


# ------------------------------------------------------------------------------------------ documentation
def default_words(spec: FieldSpec, quote: bool = True) -> str:
    """The default as a reader wants it: ``90``, ``"paper_track"`` (unquoted without ``quote``), ``true``,
    or the declared text."""
    if spec.default_text:
        return spec.default_text
    d = spec.default
    if isinstance(d, bool):
        return str(d).lower()
    if isinstance(d, str):
        return f'"{d}"' if quote else d
    if d == ():
        return "empty"
    return _g(d)


def allowed_words(spec: FieldSpec) -> str:
    """What values the field allows, in words (choices, range)."""
    if spec.allowed:
        return spec.allowed
    names = spec.choice_names()
    if names is not None:
        return ", ".join(names)
    if spec.kind is int:
        return _int_range(spec) or "any integer"
    if spec.kind is float:
        parts = [f"> {_g(spec.gt)}" if spec.gt is not None else "", f">= {_g(spec.ge)}" if spec.ge is not None else "",
                 f"<= {_g(spec.le)}" if spec.le is not None else ""]
        return ", ".join(p for p in parts if p) or "finite"
    return {bool: "true, false", tuple: "name = number", str: "any"}[spec.kind]


def field_table(specs: dict[str, FieldSpec]) -> str:
    """The markdown table of every field: name, type, default, allowed values, unit, flag, meaning."""
    rows = []
    for s in specs.values():
        kind = {str: "string", int: "integer", float: "number", bool: "boolean", tuple: "table"}[s.kind]
        rows.append((f"`{s.name}`", kind + (" or unset" if s.optional else ""), default_words(s),
                     allowed_words(s), s.unit or "-", f"`{s.flag}`" if s.flag else "-", s.help))
    return markdown_table(("field", "type", "default", "allowed", "unit", "command line", "meaning"), rows) + "\n"
