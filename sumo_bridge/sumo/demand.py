"""A user's own SUMO scenario: a ``.sumocfg`` and its demand (route, additional and vehicle-type files).

A scenario names them with ``sumocfg`` (a SUMO configuration file, or the name of a catalogue network that
ships one) and ``routes`` / ``additional`` (comma-separated file lists). The configuration is read as SUMO
reads it: its ``net-file``, ``route-files`` and ``additional-files`` are relative to the file's folder, and
its ``begin`` is where the simulation starts. SUMO itself also gets the file (``-c``), so every other
option in it (outputs, the SSM device, routing, ...) applies too, except those the run sets itself (step
length, seed, sublane resolution, collision and teleport handling: docs in :func:`sumo_command_extra`).
``routes`` / ``additional`` given beside a configuration replace its lists, as on SUMO's command line.

SUMO-side only: the SUMO-agnostic core sees the resolved files in :class:`sumo_bridge.sim.setup.Road`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sim.scenario import Scenario
from .network import CONFIG_ROOTS, DEMAND_ROOTS, catalogue, xml_root_tag as _root_tag

@dataclass(frozen=True)
class SumoFiles:
    """A scenario's SUMO input files, resolved to absolute paths.

    ``net``: the network (None: the scenario's ``network`` decides); ``routes`` / ``additional``: the demand
    and additional files SUMO loads (``-r`` / ``-a``); ``config``: the ``.sumocfg`` passed to SUMO as well
    (``-c``), None if none; ``begin_s``: the simulation's begin time [s] (the configuration's, else 0)."""

    net: Path | None = None
    routes: tuple[Path, ...] = ()
    additional: tuple[Path, ...] = ()
    config: Path | None = None
    begin_s: float = 0.0

    @property
    def has_demand(self) -> bool:
        return bool(self.routes or self.additional)


def _file_list(value: str, base: Path | None, what: str, where: str) -> tuple[Path, ...]:
    """Comma (or space) separated file names, relative to ``base`` (None: the current folder), each an
    existing file."""
    out = []
    for part in value.replace(",", " ").split():
        p = Path(part).expanduser()
        if base is not None and not p.is_absolute():
            p = base / p
        if not p.is_file():
            raise UserError(f"{what} file {p} does not exist ({where})")
        out.append(p.resolve())
    return tuple(out)


def resolve_config_path(value: str) -> Path:
    """The ``.sumocfg`` of a scenario's ``sumocfg``: a path, or the name of a catalogue network whose
    ``network.toml`` names one (``sumocfg = "..."``)."""
    entry = catalogue().get(value)
    if entry is not None:
        if entry.sumocfg is None:
            raise UserError(f"catalogue network {value} ships no SUMO configuration (sumocfg); "
                            "pass a .sumocfg file")
        return entry.sumocfg
    p = Path(value).expanduser()
    if not p.is_file():
        raise UserError(f"SUMO configuration {p} does not exist (--sumocfg)")
    return p.resolve()


def read_sumocfg(path: Path) -> SumoFiles:
    """The net, route and additional files and the begin time of a ``.sumocfg`` (paths relative to its
    folder, as SUMO resolves them). A file that is not a SUMO configuration is a UserError."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise UserError(f"SUMO configuration {path} cannot be read: {exc}") from None
    if root.tag not in CONFIG_ROOTS and not root.tag.endswith("Configuration"):
        raise UserError(f"{path} is not a SUMO configuration (its root element is <{root.tag}>, expected "
                        "<configuration>)")
    opts: dict[str, str] = {}
    for el in root.iter():
        if "value" in el.attrib and el is not root:
            opts[el.tag] = el.attrib["value"]
    # SUMO's option synonyms: net-file / n, route-files / r, additional-files / a, begin / b
    def get(*names):
        return next((opts[n] for n in names if n in opts), "")

    base = path.parent.resolve()
    where = f"named in {path}"
    net = _file_list(get("net-file", "n"), base, "network", where)
    if len(net) > 1:
        raise UserError(f"{path}: net-file names {len(net)} files; SUMO takes one network")
    begin = get("begin", "b") or "0"
    try:
        begin_s = _sumo_time(begin)
    except ValueError:
        raise UserError(f"{path}: begin {begin!r} is not a time in seconds") from None
    return SumoFiles(net=net[0] if net else None,
                     routes=_file_list(get("route-files", "r"), base, "route", where),
                     additional=_file_list(get("additional-files", "a"), base, "additional", where),
                     config=path.resolve(), begin_s=begin_s)


def _sumo_time(text: str) -> float:
    """A SUMO time value: seconds, or ``[[D:]H:]M:S``."""
    parts = [float(p) for p in text.strip().split(":")]
    t = 0.0
    for p in parts:
        t = t * 60.0 + p
    if len(parts) == 4:  # D:H:M:S
        t = ((parts[0] * 24 + parts[1]) * 60 + parts[2]) * 60 + parts[3]
    if not math.isfinite(t):
        raise ValueError(text)
    return t


def scenario_files(sc: Scenario) -> SumoFiles:
    """The SUMO files of a scenario: its ``sumocfg`` (read) and its ``routes`` / ``additional`` (which
    replace the configuration's lists), checked to exist."""
    files = SumoFiles()
    if sc.sumocfg:
        files = read_sumocfg(resolve_config_path(sc.sumocfg))
        if files.net is None:
            raise UserError(f"SUMO configuration {files.config} names no net-file")
    routes = _file_list(sc.routes, None, "route", "--routes") if sc.routes else files.routes
    additional = _file_list(sc.additional, None, "additional", "--additional") if sc.additional else files.additional
    for p in routes + additional:
        tag = _root_tag(p)
        if tag and tag not in DEMAND_ROOTS:
            raise UserError(f"{p} is not a SUMO route or additional file (its root element is <{tag}>, expected "
                            "<routes> or <additional>)")
    for p in routes + additional:
        _refuse_ego_id(p)
    if sc.ego_depart_s is not None and sc.ego_depart_s < files.begin_s:
        raise UserError(f"--ego-depart {sc.ego_depart_s:g} s is before the simulation's begin "
                        f"({files.begin_s:g} s in {files.config}): the ego cannot enter before SUMO starts")
    return SumoFiles(net=files.net, routes=routes, additional=additional, config=files.config,
                     begin_s=files.begin_s)


EGO_ID = "ego"
"""The SUMO id of the run's ego (``sumo_bridge.sumo.backend.EGO``)."""

_VEHICLE_TAGS = ("vehicle", "trip", "person", "container")


def _refuse_ego_id(path: Path) -> None:
    """A vehicle (or trip, person) of the user's demand with the ego's id would make SUMO refuse the ego
    ("already exists"): one error naming the file and what to do."""
    import gzip

    opener = gzip.open if str(path).endswith(".gz") else open
    try:
        with opener(path, "rb") as fh:
            for _ev, el in ET.iterparse(fh, events=("start",)):
                if el.tag in _VEHICLE_TAGS and el.get("id") == EGO_ID:
                    raise UserError(f"{path} defines a {el.tag} with id {EGO_ID!r}, the id the run gives its own "
                                    f"ego in SUMO (SUMO allows one vehicle per id): rename it in that file")
    except (ET.ParseError, OSError):
        return  # SUMO reports an unreadable file itself


def network_of(sc: Scenario) -> str:
    """The network a scenario drives on: its configuration's net-file when it has one, else ``network``.
    A configuration together with another ``network`` is a UserError (the configuration names its net)."""
    if not sc.sumocfg:
        return sc.network
    files = read_sumocfg(resolve_config_path(sc.sumocfg))
    if files.net is None:
        raise UserError(f"SUMO configuration {files.config} names no net-file")
    if sc.network not in ("", DEFAULT_NETWORK):
        p = Path(sc.network).expanduser()
        if not (p.is_file() and p.resolve() == files.net):
            raise UserError(f"give either --sumocfg (its net is {files.net}) or --network {sc.network}, not both")
    entry = catalogue().get(sc.sumocfg)
    if entry is not None and entry.net_file == files.net:  # a catalogue scenario: its entry's routes too
        return entry.name
    return str(files.net)


DEFAULT_NETWORK = Scenario.__dataclass_fields__["network"].default


def sumo_command_extra(files: SumoFiles, end_s: float) -> list[str]:
    """SUMO options for the scenario's files: ``-c`` the configuration (its other options apply), ``-r`` /
    ``-a`` the demand (absolute paths), and ``--end`` after the run so the configuration's end cannot cut
    it short. The run's own options (step length, seed, sublane resolution, collision and teleport
    handling) come after ``-c`` on the command line and override the file's, as SUMO does."""
    out: list[str] = []
    if files.config is not None:
        out += ["-c", str(files.config), "--end", repr(float(end_s))]
    # an explicit empty list would not clear the configuration's: SUMO needs a value, so a file's own list
    # is replaced only by a non-empty one (scenario_files has already merged them)
    if files.routes:
        out += ["-r", ",".join(str(p) for p in files.routes)]
    if files.additional:
        out += ["-a", ",".join(str(p) for p in files.additional)]
    return out


__all__ = ["SumoFiles", "read_sumocfg", "scenario_files", "network_of",
           "resolve_config_path", "sumo_command_extra"]
