"""SUMO's own outputs and messages, per run: the user's ``.sumocfg`` outputs in the run's folder, and nothing
overridden in silence.

A user's configuration names outputs (``tripinfo-output``, ``summary-output``, ``fcd-output``, the SSM
device's ``device.ssm.file``, ...) relative to its own folder. Written there, every run would overwrite the
last, and in a batch only one run's files would survive. :func:`plan_outputs` moves each into the run's
folder under the user's own file name (a relative path keeps its sub-folders; an absolute one, or one that
climbs out with ``..``, keeps its last part), and gives the outputs that SUMO writes every step a period a
user reads (:data:`PERIOD_DEFAULTS`), unless the configuration sets one.

SUMO's warnings go to ``sumo.log`` in the run's folder (``--error-log``; the console stays quiet, so a
progress bar is not broken up), counted by :func:`count_warnings`. :func:`override_notes` names every
option of the configuration that the run's command line replaces, one ``note:`` line each.

Outputs defined inside additional files (``edgeData``, detectors, ...) carry their file name in that file,
which SUMO resolves next to it: they are not moved, and :func:`additional_output_notes` says so.

SUMO-side only, no SUMO running: reads XML and builds command-line options.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path, PurePath

OUTPUT_FILE_OPTIONS: dict[str, tuple[str, ...]] = {
    "netstate-dump": ("ndump", "netstate", "netstate-output"),
    "emission-output": (), "battery-output": (), "elechybrid-output": (), "chargingstations-output": (),
    "overheadwiresegments-output": (), "substations-output": (),
    "fcd-output": (), "person-fcd-output": ("person-fcd",), "full-output": (), "queue-output": (),
    "vtk-output": (), "amitran-output": (), "summary-output": ("summary",), "person-summary-output": (),
    "tripinfo-output": ("tripinfo",), "personinfo-output": ("personinfo",), "vehroute-output": ("vehroutes",),
    "personroute-output": ("personroutes",), "link-output": (), "railsignal-block-output": (),
    "railsignal-vehicle-output": (), "bt-output": (), "lanechange-output": (), "stop-output": (),
    "collision-output": (), "edgedata-output": (), "lanedata-output": (), "statistic-output": ("statistics-output",),
    "deadlock-output": (), "save-state.files": (), "pedestrian.jupedsim.wkt": (), "pedestrian.jupedsim.py": (),
    "device.rerouting.output": (), "device.ssm.file": (), "device.toc.file": (),
    "device.taxi.dispatch-algorithm.output": (), "device.taxi.idle-algorithm.output": (),
    "log": ("l", "log-file"), "message-log": (),
}
"""Every SUMO 1.28 option that names a file SUMO writes (from ``sumo --save-template``: the FILE options of its
output and report sections and the devices' output files), with its synonyms. ``error-log`` is not here: the
run's ``sumo.log`` takes it. ``tests/sumo/test_outputs.py`` checks the list against the installed SUMO."""

PERIOD_DEFAULTS: dict[str, tuple[str, str]] = {
    "summary-output": ("summary-output.period", "1"),
    "queue-output": ("queue-output.period", "1"),
    "fcd-output": ("device.fcd.period", "0.1"),
    "emission-output": ("device.emissions.period", "0.1"),
}
"""output -> (its period option, the run's default period [s]). SUMO writes these every simulation step
unless told otherwise, which at the run's 0.01 s step is 100 records per simulated second (a 230 s summary
output was 5.8 MB): aggregated counts once a second, trajectories ten times a second. A period set in the
configuration (or ``-1``/``0``: every step) is kept."""

RUN_OPTION_MEANING: dict[str, str] = {
    "step-length": "the run's SUMO step (sumo_step_s, --sumo-step)",
    "seed": "the run's seed (--seed)",
    "lateral-resolution": "the run's sublane resolution (sumo_lateral_resolution_m, --sumo-lateral-resolution)",
    "collision.action": "collisions are warned about and counted by the run",
    "collision.check-junctions": "collisions are checked on junctions too",
    "time-to-teleport": "no jam teleports (SUMO must not move the ego)",
    "end": "SUMO runs past the run's end (its ego depart + duration + 60 s), so the configuration cannot cut it short",
    "no-warnings": "SUMO's warnings go to the run's sumo.log instead of the console",
    "error-log": "SUMO's warnings and errors go to the run's sumo.log",
    "no-step-log": "no step log on the console",
    "duration-log.disable": "no duration log on the console",
}
"""Why the run sets each option it sets on SUMO's command line (the text of its ``note:`` line)."""

SYNONYMS: dict[str, str] = {
    **{s: name for name, syn in OUTPUT_FILE_OPTIONS.items() for s in syn},
    "e": "end", "b": "begin", "W": "no-warnings", "suppress-warnings": "no-warnings", "srand": "seed",
    "no-duration-log": "duration-log.disable", "n": "net-file", "net": "net-file", "r": "route-files",
    "routes": "route-files", "a": "additional-files", "additional": "additional-files",
}
"""SUMO's synonyms of the options read here -> the option's name."""

LOG_NAME = "sumo.log"
PARTIAL_LOG_NAME = "sumo.log.partial"
"""SUMO's log while its run starts: a start that fails (a bad scenario found once SUMO is up, such as traffic
that does not fit) must not replace the ``sumo.log`` of a result already in the folder."""
"""The run folder's file of SUMO's warnings and errors."""


def config_options(path: Path) -> dict[str, str]:
    """Every option a ``.sumocfg`` sets: {option name (synonyms resolved): value}."""
    root = ET.parse(path).getroot()
    return {SYNONYMS.get(el.tag, el.tag): el.attrib["value"] for el in root.iter()
            if el is not root and "value" in el.attrib}


def _target(value: str, cfg_dir: Path, run_dir: Path) -> Path:
    """Where an output named ``value`` in a configuration goes in the run's folder: its relative path, or
    only its file name when it is absolute or climbs out of the configuration's folder."""
    p = PurePath(value)
    if p.is_absolute() or ".." in p.parts:
        return run_dir / p.name
    return run_dir / p


def _is_disabled(value: str) -> bool:
    return value.strip() in ("", "nul", "NUL", "/dev/null")


@dataclass(frozen=True)
class SumoOutputs:
    """The outputs of one run's SUMO.

    ``args``: options for SUMO's command line (after the configuration's ``-c``, so they win);
    ``files``: (option, path) of each output the configuration names, in the run's folder; ``notes``: one
    line per option moved or given a period; ``log``: the run's ``sumo.log`` (SUMO writes it as
    ``sumo.log.partial`` until the run has started: :func:`settle_log`); ``tripinfo``: the tripinfo file (the
    ego's arrival is written there when the run ends), or None."""

    args: tuple[str, ...] = ()
    files: tuple[tuple[str, Path], ...] = ()
    notes: tuple[str, ...] = ()
    log: Path | None = None
    tripinfo: Path | None = None
    periods: dict[str, str] = field(default_factory=dict)

    def make_folders(self) -> None:
        """Create the folders the outputs go to (SUMO does not)."""
        for p in [self.log, *(f for _n, f in self.files)]:
            if p is not None:
                p.parent.mkdir(parents=True, exist_ok=True)


def plan_outputs(cfg: Path | None, run_dir: Path, label: str | None = None) -> SumoOutputs:
    """The run's SUMO outputs: those the configuration ``cfg`` names (None: none), moved into
    ``run_dir``; periods for the per-step ones; SUMO's warnings into ``run_dir/sumo.log``.

    ``label``: how the notes name the run's folder (default its path; a batch names it
    ``DIR/runs/<run_id>/``)."""
    run_dir = Path(run_dir)
    where = label or str(run_dir)
    args: list[str] = ["--error-log", str(run_dir / PARTIAL_LOG_NAME)]
    files, notes, periods = [], [], {}
    opts = config_options(cfg) if cfg is not None else {}
    taken: set[Path] = {run_dir / LOG_NAME}
    tripinfo = None
    for name in OUTPUT_FILE_OPTIONS:
        value = opts.get(name, "")
        if _is_disabled(value):
            continue
        target = _target(value, cfg.parent, run_dir)
        if target in taken:  # two options of one name (out/a.xml, other/a.xml outside): keep both
            target = target.with_name(f"{name}.{target.name}")
        taken.add(target)
        args += [f"--{name}", str(target)]
        files.append((name, target))
        if name == "tripinfo-output":
            tripinfo = target
        shown = (cfg.parent / value) if not PurePath(value).is_absolute() else Path(value)
        line = f"{name}: written to {where}/{target.relative_to(run_dir)}, not {shown} (each run its own)"
        if name in PERIOD_DEFAULTS:
            opt, period = PERIOD_DEFAULTS[name]
            if opt in opts:
                periods[name] = opts[opt]
            else:
                args += [f"--{opt}", period]
                periods[name] = period
                line += f", every {period} s ({opt}; set it in the configuration to change)"
        notes.append(line)
    return SumoOutputs(args=tuple(args), files=tuple(files), notes=tuple(notes), log=run_dir / LOG_NAME,
                       tripinfo=tripinfo, periods=periods)


def _command_options(cmd: list[str]) -> dict[str, str]:
    """{option: value} of a SUMO command line (``--name value`` pairs; the binary and ``-c`` skipped)."""
    out: dict[str, str] = {}
    i = 1
    while i < len(cmd):
        tok = cmd[i]
        if tok.startswith("--") and i + 1 < len(cmd) and not cmd[i + 1].startswith("--"):
            out[tok[2:]] = cmd[i + 1]
            i += 2
        else:
            i += 1
    return out


def _same(a: str, b: str) -> bool:
    """Whether two option values mean the same (numbers compared as numbers, booleans as booleans)."""
    a, b = a.strip(), b.strip()
    bools = {"true": True, "1": True, "yes": True, "on": True, "false": False, "0": False, "no": False, "off": False}
    try:
        return math.isclose(float(a), float(b), rel_tol=0.0, abs_tol=1e-12)
    except ValueError:
        pass
    if a.lower() in bools and b.lower() in bools:
        return bools[a.lower()] == bools[b.lower()]
    return a == b


def override_notes(cfg: Path, cmd: list[str]) -> list[str]:
    """One line per option of the configuration ``cfg`` that the SUMO command line ``cmd`` replaces with
    another value (the outputs excepted: :func:`plan_outputs` has their lines): what the file says, what
    the run uses, and why."""
    opts = config_options(cfg)
    run = _command_options(cmd)
    notes = []
    for name, value in opts.items():
        if name in OUTPUT_FILE_OPTIONS or name not in run or _same(value, run[name]):
            continue
        why = RUN_OPTION_MEANING.get(name, "set by the run")
        notes.append(f"{name} {value} in {cfg.name} is overridden: the run uses {run[name]} ({why})")
    return notes


ADDITIONAL_OUTPUTS = ("edgeData", "laneData", "edgeEmissions", "laneEmissions", "edgeNoise", "laneNoise",
                      "inductionLoop", "e1Detector", "instantInductionLoop", "laneAreaDetector", "e2Detector",
                      "multiLaneAreaDetector", "entryExitDetector", "e3Detector", "routeProbe", "vTypeProbe",
                      "calibrator", "chargingStation", "overheadWireSegment")
"""Elements of SUMO additional files that write a file of their own (their ``file`` or ``output``
attribute)."""


def additional_output_notes(additional: tuple[Path, ...] | list[Path]) -> list[str]:
    """One line per output that an additional file defines: SUMO writes it next to that file, so every run
    overwrites it (it is not moved into the run's folder)."""
    notes = []
    for path in additional:
        try:
            root = ET.parse(path).getroot()
        except (ET.ParseError, OSError):
            continue
        seen = set()
        for el in root.iter():
            if el.tag not in ADDITIONAL_OUTPUTS:
                continue
            f = el.attrib.get("file") or el.attrib.get("output")
            if not f or _is_disabled(f) or f in seen:
                continue
            seen.add(f)
            notes.append(f"<{el.tag} id={el.attrib.get('id', '?')!r}> in {path.name} writes {f} next to "
                         f"{path.name} (SUMO resolves it there): every run overwrites it; not moved into the "
                         "run's folder")
    return notes


def run_outputs(backend, road, cmd: list[str]) -> list[str]:
    """The options a SumoBackend adds to its command line ``cmd`` for its run's folder
    (``backend.outputs``, a :class:`SumoOutputs`; none if it has none): the outputs moved there and
    ``sumo.log``. Sets ``backend.notes`` (every overridden option of the user's configuration, the moved
    outputs, the outputs its additional files write) and hands each to ``backend.note`` if set."""
    plan = getattr(backend, "outputs", None)
    if plan is None:  # no run folder (a backend used on its own): the configuration's outputs are not written
        return disabled_outputs(road.sumo_config)
    plan.make_folders()
    args = list(plan.args)
    notes = override_notes(road.sumo_config, cmd + args) if road.sumo_config is not None else []
    notes += list(plan.notes) + additional_output_notes(road.additional_files)
    backend.notes = notes
    if getattr(backend, "note", None) is not None:
        for line in notes:
            backend.note(line)
    return args


def scenario_notes(sc, run_dir: Path, label: str | None = None) -> list[str]:
    """The notes a scenario's run will give (:func:`run_outputs`), without starting SUMO or building its
    road: the options of its ``.sumocfg`` that the run overrides, its outputs moved into ``run_dir``
    (named ``label`` in the lines), the outputs its additional files write. Empty without a
    configuration or demand files."""
    from .demand import scenario_files, sumo_command_extra
    from .session import sumo_command

    files = scenario_files(sc)
    if files.config is None and not files.additional:
        return []
    notes: list[str] = []
    plan = plan_outputs(files.config, Path(run_dir), label)
    if files.config is not None:
        t_insert = max(files.begin_s, files.begin_s if sc.ego_depart_s is None else sc.ego_depart_s)
        cmd = sumo_command(files.net or Path("net.xml"), sc.sumo_step_s, sc.seed,
                           lateral_resolution_m=sc.sumo_lateral_resolution_m,
                           extra=sumo_command_extra(files, t_insert + sc.duration_s + 60.0))
        notes += override_notes(files.config, cmd + list(plan.args))
    return notes + list(plan.notes) + additional_output_notes(files.additional)


def disabled_outputs(cfg: Path | None) -> list[str]:
    """Options that switch off every output a configuration names (SUMO writes ``NUL`` nowhere): a SUMO
    started without a run folder must not write into the configuration's folder (a catalogue scenario's
    is inside the package)."""
    if cfg is None:
        return []
    opts = config_options(cfg)
    return [a for name in OUTPUT_FILE_OPTIONS if not _is_disabled(opts.get(name, "")) for a in (f"--{name}", "NUL")]


def settle_log(plan: SumoOutputs | None, started: bool) -> None:
    """After SUMO has closed: the run's log becomes ``sumo.log`` if the run started (its ego was inserted),
    else it is dropped, so an earlier run's ``sumo.log`` in the folder stays as it was."""
    if plan is None or plan.log is None:
        return
    partial = plan.log.with_name(PARTIAL_LOG_NAME)
    try:
        if started:
            os.replace(partial, plan.log)
        else:
            partial.unlink()
    except FileNotFoundError:
        pass


def end_ego_trip(backend, ego_id: str = "ego") -> None:
    """At the end of a run with SUMO outputs, remove the ego from SUMO through TraCI, so that SUMO writes
    its arrival (tripinfo, vehroute, ...) at the time the run ended, whatever ended it (SUMO writes only
    vehicles that arrive; ``vaporized="traci"`` in tripinfo)."""
    plan = getattr(backend, "outputs", None)
    api = getattr(backend, "api", None)
    if plan is None or not plan.files or api is None:
        return
    try:
        import traci.constants as tc

        api.vehicle.remove(ego_id, tc.REMOVE_VAPORIZED)
    except Exception:  # the ego is gone already (SUMO removed or teleported it): SUMO wrote its trip then
        pass


_WARNING = re.compile(r"^Warning: ", re.M)


def count_warnings(log: Path | None) -> int:
    """SUMO's warnings in a run's ``sumo.log`` (0 if there is none)."""
    if log is None:
        return 0
    try:
        return len(_WARNING.findall(Path(log).read_text(errors="replace")))
    except OSError:
        return 0


def annotate_ego_tripinfo(tripinfo: Path, ego_id: str, text: str) -> bool:
    """Put ``text`` (the run's end reason) beside the ego's ``<tripinfo>`` in SUMO's tripinfo output, as an
    XML comment right before it: SUMO's ``vaporized`` attribute allows only its own codes (its schema
    enumerates them), and a comment keeps the file valid for SUMO's tools. False if the ego is not there."""
    try:
        data = Path(tripinfo).read_text()
    except OSError:
        return False
    m = re.search(r'^(\s*)<tripinfo id="' + re.escape(ego_id) + '"', data, re.M)
    if m is None:
        return False
    safe = text.replace("--", "- -")
    data = data[: m.start()] + f"{m.group(1)}<!-- lateral-study: {safe} -->\n" + data[m.start():]
    from ..sim.results import atomic_write_text

    atomic_write_text(Path(tripinfo), data)
    return True


__all__ = ["OUTPUT_FILE_OPTIONS", "PERIOD_DEFAULTS", "SumoOutputs", "plan_outputs", "override_notes", "run_outputs",
           "end_ego_trip", "scenario_notes",
           "additional_output_notes", "count_warnings", "annotate_ego_tripinfo", "config_options", "LOG_NAME"]
