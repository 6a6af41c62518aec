"""The demand's time before the ego departs (``ego_depart_s``): a fast warm-up that Ctrl-C stops.

A user's demand runs from SUMO's begin; the ego enters at ``ego_depart_s``. Run at the run's own 0.01 s
step, that warm-up is 100 SUMO steps per simulated second, and as one libsumo call it could not be
interrupted (``--ego-depart 800`` on a city demand took 13 min, Ctrl-C was ignored until the end). Here:

- **At the configuration's own step, loaded as SUMO's saved state.** The warm-up runs in its own SUMO at
  ``warmup_step_s`` (default: the ``.sumocfg``'s ``step-length``, else SUMO's default 1 s: the step the
  demand was written for) to the last point of that step's grid at or before the depart time, saves SUMO's
  state (``simulation.saveState``: every vehicle with its lane, position, speed and route, the ones still
  waiting to be inserted, the flows' progress, the signals' phases) and the run's SUMO starts from it
  (``--load-state``, ``--begin``) at its own step; the rest up to the depart time, less than one warm-up
  step, runs at the run's step. What SUMO's state does not hold (SUMO's documentation, *Simulation/
  SaveAndLoad*): lane-changing and car-following models' internal memory, persons, and the random number
  generators' state (the run's SUMO starts them from the seed); the configuration's outputs of the warm-up
  are not kept (they go to a temporary folder), so the run's SUMO outputs start at the handover.
- **Cached by content.** The state file is kept in ``<user cache dir>/warmup/`` under a key over the SUMO
  version, the warm-up's command line with every file it names replaced by its content hash, the step and
  the handover time: the next run of the same scenario (another controller, a batch) loads it at once.
- **In interruptible chunks.** SUMO advances in chunks of about :data:`CHUNK_WALL_S` of wall time; between
  chunks the run's stop flag (Ctrl-C, SIGTERM) is read and a progress line (SUMO time, vehicles) is
  reported. A stop raises :class:`WarmupInterrupted` (a KeyboardInterrupt): the run ends as interrupted
  with its files.

``warmup_step_s`` equal to the run's ``sumo_step_s`` warms up in the run's own SUMO at its step, as before,
in chunks (no state file): the slow, exact reference. The measurements are in the README (section Bring
your own scenario).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from vehiclemodel import jitcache as lateral_cache

from .session import sumo_session, sumo_version

FORMAT = 1
"""Version of the cached state's key (bumped when the warm-up changes what it saves)."""

CHUNK_WALL_S = 0.1
"""Wall time a warm-up chunk aims at [s]: the stop flag and the progress line are checked between chunks."""

DEFAULT_SUMO_STEP_S = 1.0
"""SUMO's default ``step-length`` [s], the warm-up step of a configuration that sets none."""

STATE_PRECISION = 8
"""Digits after the point of the saved state's positions, speeds and times (``--save-state.precision``)."""

MAX_CACHED = 32
"""Cached warm-up states kept (the least recently used beyond are deleted)."""

_OUTPUT_OPTION = re.compile(r"(output|\.file|-dump|^log|-log|^save-state\.files)$")
"""Configuration options that name a file SUMO writes (outputs, device files, logs)."""


class WarmupInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) during the warm-up, before the ego departed: ``sumo_time_s`` where SUMO was."""

    def __init__(self, sumo_time_s: float, depart_s: float):
        super().__init__(f"interrupted during SUMO's warm-up at SUMO time {sumo_time_s:.0f} s, before the ego's "
                         f"departure at {depart_s:g} s")
        self.sumo_time_s = sumo_time_s
        self.depart_s = depart_s


Progress = Callable[[float, float, int, float, str], None]
"""``progress(sumo_time_s, depart_s, n_vehicles, wall_s, note)``: a warm-up progress report (``note`` "start"
first, "" while running; "done", "cached" or "interrupted" at the end)."""


def config_step_s(config: Path | None) -> float:
    """The ``step-length`` of a ``.sumocfg`` [s] (SUMO's default 1 s when it sets none, or without one)."""
    if config is None:
        return DEFAULT_SUMO_STEP_S
    try:
        root = ET.parse(config).getroot()
    except (ET.ParseError, OSError):
        return DEFAULT_SUMO_STEP_S
    for el in root.iter():
        if el.tag == "step-length" and "value" in el.attrib:
            try:
                return float(el.attrib["value"])
            except ValueError:
                break
    return DEFAULT_SUMO_STEP_S


def _output_options(config: Path | None) -> list[str]:
    """The options of a ``.sumocfg`` that name files SUMO writes (``tripinfo-output``, ``device.ssm.file``,
    ``log``, ...)."""
    if config is None:
        return []
    try:
        root = ET.parse(config).getroot()
    except (ET.ParseError, OSError):
        return []
    return [el.tag for el in root.iter() if el is not root and "value" in el.attrib and el.attrib["value"]
            and _OUTPUT_OPTION.search(el.tag)]


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _with_step(cmd: list[str], step_s: float) -> list[str]:
    """``cmd`` with its ``--step-length`` value replaced."""
    out = list(cmd)
    i = out.index("--step-length")
    out[i + 1] = repr(float(step_s))
    return out


@dataclass
class Warmup:
    """The warm-up of one run (module docstring): ``cmd`` the run's SUMO command line, ``begin_s`` SUMO's
    begin, ``depart_s`` the ego's departure, ``run_step_s`` the run's step and ``warm_step_s`` the warm-up's
    [s]; ``config`` the user's ``.sumocfg`` (its outputs are diverted during the warm-up)."""

    cmd: list[str]
    begin_s: float
    depart_s: float
    run_step_s: float
    warm_step_s: float
    config: Path | None = None
    progress: Progress | None = None
    should_stop: Callable[[], bool] | None = None
    report: dict = field(default_factory=dict)

    @property
    def handover_s(self) -> float:
        """The SUMO time the saved state is taken at: the last point of the warm-up step's grid from begin at
        or before the departure (the departure itself when the warm-up runs at the run's step) [s]."""
        if not self.uses_state:
            return self.depart_s
        n = math.floor((self.depart_s - self.begin_s) / self.warm_step_s + 1e-9)
        return round(self.begin_s + n * self.warm_step_s, 3)

    @property
    def uses_state(self) -> bool:
        """Whether the warm-up runs in its own SUMO at its coarser step and hands over a saved state."""
        return (self.warm_step_s > self.run_step_s * (1 + 1e-9)
                and self.depart_s - self.begin_s >= self.warm_step_s - 1e-9)

    def load_options(self) -> list[str]:
        """Run the state warm-up (or take its cached state) and return the options that start the run's SUMO
        from it (``--load-state FILE --begin T``); [] when there is none to run."""
        if self.depart_s <= self.begin_s + 1e-9 or not self.uses_state:
            return []
        t_h = self.handover_s
        state = self._state_file(t_h)
        return ["--load-state", str(state), "--begin", repr(float(t_h))]

    def finish(self, api) -> None:
        """Advance the run's SUMO (``api``) from where it is to the departure at the run's step, in chunks."""
        if self.depart_s > api.simulation.getTime() + 1e-9:
            t0 = time.perf_counter()
            self._advance(api, self.depart_s, t0, announce=not self.uses_state)
            self.report.setdefault("wall_run_step_s", time.perf_counter() - t0)
            if not self.uses_state:
                self._say(api, t0, "done")

    # ------------------------------------------------------------------ the state warm-up
    def key(self, t_h: float) -> str:
        """The content key of the state at ``t_h``: SUMO's version, the warm-up's command line with every file
        it names replaced by its sha256, the warm-up step and ``t_h``."""
        args = []
        for a in self._warm_cmd(Path("OUT"))[1:]:
            parts = a.split(",")
            if all(p and Path(p).is_file() for p in parts):
                a = ",".join("sha256:" + _file_digest(Path(p)) for p in parts)
            args.append(a)
        doc = {"format": FORMAT, "sumo": sumo_version(), "args": args, "handover_s": t_h}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()

    def _warm_cmd(self, out_dir: Path) -> list[str]:
        """The warm-up's SUMO command line: the run's at the warm-up step, the configuration's outputs sent to
        ``out_dir``."""
        # positions and speeds to 1e-8 (SUMO's default state precision, 2 digits, rounds them to 1 cm and
        # 0.01 m/s: the loaded vehicles were not those of the warm-up, measured)
        cmd = _with_step(self.cmd, self.warm_step_s) + ["--save-state.precision", str(STATE_PRECISION)]
        for opt in _output_options(self.config):
            cmd += [f"--{opt}", str(out_dir / f"{opt}.xml")]
        return cmd

    def _state_file(self, t_h: float) -> Path:
        folder = lateral_cache.user_cache_dir()
        folder = Path(tempfile.mkdtemp(prefix="lateral-study-warmup-")) if folder is None else folder / "warmup"
        folder.mkdir(parents=True, exist_ok=True)
        key = self.key(t_h)
        state = folder / f"{key}.xml.gz"
        t0 = time.perf_counter()
        if state.is_file():
            os.utime(state)
            self.report.update(mode="cached", state=str(state), wall_state_s=0.0)
            if self.progress is not None:
                self.progress(t_h, self.depart_s, -1, time.perf_counter() - t0, "cached")
            return state
        out = Path(tempfile.mkdtemp(prefix="lateral-study-warmup-out-"))
        try:
            with sumo_session(self._warm_cmd(out), "libsumo") as api:  # a warm-up has no GUI: libsumo
                self._advance(api, t_h, t0)
                tmp = folder / f".{key}.{os.getpid()}.tmp.xml.gz"
                api.simulation.saveState(str(tmp))
                os.replace(tmp, state)
                self._say(api, t0, "done")
        finally:
            shutil.rmtree(out, ignore_errors=True)
        self.report.update(mode="state", state=str(state), wall_state_s=time.perf_counter() - t0)
        _prune(folder)
        return state

    # ------------------------------------------------------------------ chunks
    def _advance(self, api, target_s: float, t0: float, announce: bool = True) -> None:
        """Step ``api`` to ``target_s`` in chunks of about CHUNK_WALL_S, reading the stop flag and reporting
        progress between them; WarmupInterrupted when stopped."""
        step = float(api.simulation.getDeltaT())
        n_steps = 1
        if announce:
            self._say(api, t0, "start")
        while api.simulation.getTime() < target_s - 1e-9:
            if self.should_stop is not None and self.should_stop():
                self._say(api, t0, "interrupted")
                raise WarmupInterrupted(api.simulation.getTime(), self.depart_s)
            c0 = time.perf_counter()
            api.simulationStep(min(target_s, api.simulation.getTime() + n_steps * step))
            dt = time.perf_counter() - c0
            # the next chunk's size from this one's wall time (at most doubled, so a jam cannot overshoot)
            n_steps = max(1, min(2 * n_steps, int(n_steps * CHUNK_WALL_S / max(dt, 1e-4))))
            self._say(api, t0, "")

    def _say(self, api, t0: float, note: str) -> None:
        if self.progress is not None:
            self.progress(api.simulation.getTime(), self.depart_s, int(api.vehicle.getIDCount()),
                          time.perf_counter() - t0, note)


def _prune(folder: Path) -> None:
    """Keep the MAX_CACHED most recently used states of ``folder``."""
    try:
        files = sorted(folder.glob("*.xml.gz"), key=lambda p: p.stat().st_mtime, reverse=True)
        for p in files[MAX_CACHED:]:
            p.unlink()
    except OSError:
        pass


__all__ = ["Warmup", "WarmupInterrupted", "config_step_s", "CHUNK_WALL_S"]
