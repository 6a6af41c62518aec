"""Start and stop SUMO (libsumo by default, TraCI over a socket on request), always closing it.

libsumo allows one simulation per process, so a process holds at most one :class:`SumoSession` at a time.
"""

from __future__ import annotations

import contextlib
import io
from contextlib import contextmanager
from pathlib import Path

import sumolib

from ..errors import UserError

# Note: LIBSUMO_AS_TRACI must not be set: it turns ``import traci`` into libsumo, and the TraCI backend
# (and its benchmark) would silently measure libsumo.


def sumo_version() -> str:
    """SUMO's version string, e.g. ``v1_28_0+0000-...`` ("unknown" if sumolib cannot tell)."""
    try:
        import sumolib.version

        return sumolib.version.gitDescribe()
    except Exception:  # pragma: no cover
        return "unknown"


def sumo_binary(gui: bool = False) -> str:
    return sumolib.checkBinary("sumo-gui" if gui else "sumo")


def sumo_command(net_file: Path, step_length_s: float, seed: int, gui: bool = False,
                 extra: list[str] | None = None, lateral_resolution_m: float = 0.8) -> list[str]:
    """The SUMO command line: sublane model on (unless ``lateral_resolution_m`` is 0), collisions warned
    and checked at junctions, no jam teleports (sumo-coupling.md 3.1), seeded."""
    cmd = [
        sumo_binary(gui), "-n", str(net_file),
        "--step-length", repr(float(step_length_s)),
    ]
    if lateral_resolution_m > 0:
        cmd += ["--lateral-resolution", repr(float(lateral_resolution_m))]
    cmd += [
        "--collision.action", "warn",
        "--collision.check-junctions", "true",
        "--time-to-teleport", "-1",
        "--seed", str(int(seed)),
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--duration-log.disable", "true",
    ]
    if gui:
        cmd += ["--start", "true", "--quit-on-end", "true"]
    return cmd + list(extra or [])


class _Capture:
    def __init__(self):
        self.file = None

    def read(self) -> str:
        if self.file is None:
            return ""
        self.file.seek(0)
        return self.file.read().decode(errors="replace")


@contextmanager
def _captured_stderr():
    """Capture file descriptor 2 (SUMO's C++ error messages) while starting SUMO, so a failure is one
    clear line of ours instead of SUMO's own multi-line output."""
    import os
    import tempfile

    cap = _Capture()
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2: nothing to capture
        yield cap
        return
    cap.file = tempfile.TemporaryFile()
    try:
        os.dup2(cap.file.fileno(), 2)
        yield cap
    finally:
        os.dup2(saved, 2)
        os.close(saved)


@contextmanager
def sumo_session(cmd: list[str], backend: str = "libsumo"):
    """Context manager yielding the started SUMO API module (``libsumo`` or ``traci``); always closes."""
    if backend == "libsumo":
        import libsumo as api
    elif backend == "traci":
        import traci as api
    else:
        raise UserError(f"unknown SUMO backend {backend!r}; expected 'libsumo' or 'traci'")
    err_text = ""
    try:
        with _captured_stderr() as cap, contextlib.redirect_stdout(io.StringIO()):  # TraCI's "Retrying"
            api.start(cmd)
    except Exception as exc:  # libsumo raises its own TraCIException / FatalTraCIError types
        err_text = cap.read()
        detail = (err_text.strip().splitlines() or [str(exc).strip() or type(exc).__name__])[0]
        raise UserError(f"SUMO failed to start on {cmd[2]}: {detail}") from None
    try:
        yield api
    finally:
        try:
            api.close()
        except Exception:
            pass
