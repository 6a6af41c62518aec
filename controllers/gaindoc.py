"""The gains of every law, documented from their dataclasses: ``lateral-study controllers``.

A gains dataclass documents each field on its line (``controllers/stanley.py``)::

    k: float = 2.5  # cross-track gain k of atan(k e / v_x) [1/s]
    feedforward: float = 1.0  # 1: add atan(L kappa)

The comment is the gain's meaning; its first ``[...]`` is the unit (``[-]``: dimensionless). Without a
bracket the unit comes from the name's suffix (``lookahead_base_m`` -> m), and a meaning that starts with
``0:`` or ``1:`` marks a switch (unit ``0/1``).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass

from .base import ControllerSpec

SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("_mps2", "m/s^2"), ("_mps3", "m/s^3"), ("_mps", "m/s"), ("_radps", "rad/s"), ("_rad", "rad"),
    ("_1ps", "1/s"), ("_1pm", "1/m"), ("_m", "m"), ("_s", "s"), ("_kg", "kg"),
)
"""Unit of a name suffix (longest first where one is the end of another)."""

_FIELD = re.compile(r"^\s*(?P<name>\w+)\s*:\s*[\w\[\], |.]+?\s*=\s*(?P<value>[^#]+?)\s*(?:#\s*(?P<doc>.*))?$")


@dataclass(frozen=True)
class GainDoc:
    """One gain of one law."""

    name: str
    unit: str
    meaning: str
    defaults: dict  # configuration -> default value


def _unit_of(name: str, doc: str) -> tuple[str, str]:
    m = re.search(r"\[([^\]]*)\]", doc)
    if m:
        meaning = (doc[: m.start()] + doc[m.end():]).strip()
        return m.group(1).strip(), re.sub(r"\s{2,}", " ", meaning).strip(" ,;")
    if re.match(r"^[01]\s*:", doc):
        return "0/1", doc
    for suffix, unit in SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit, doc
    return "-", doc


def field_comments(cls) -> dict[str, str]:
    """{field name: its line comment} of a dataclass, read from its source and its dataclass bases' (a
    field declared in a base is documented there; "" where there is no comment)."""
    out = {}
    names = {f.name for f in dataclasses.fields(cls)}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            lines = inspect.getsource(klass).splitlines()
        except (OSError, TypeError):  # pragma: no cover - no source (frozen app)
            continue
        for line in lines:
            m = _FIELD.match(line)
            if m and m.group("name") in names:
                out[m.group("name")] = (m.group("doc") or "").strip()
    return out


def gain_docs(spec: ControllerSpec, configs=("paper", "realistic")) -> list[GainDoc]:
    """The gains of ``spec`` with unit, meaning and the default in each configuration."""
    per_config = {c: spec.default_gains(c) for c in configs}
    cls = type(next(iter(per_config.values())))
    comments = field_comments(cls)
    out = []
    for f in dataclasses.fields(cls):
        unit, meaning = _unit_of(f.name, comments.get(f.name, ""))
        out.append(GainDoc(f.name, unit, meaning, {c: float(getattr(g, f.name)) for c, g in per_config.items()}))
    return out


__all__ = ["GainDoc", "gain_docs", "field_comments", "SUFFIX_UNITS"]
