"""Start and stop SUMO (libsumo by default, TraCI over a socket on request), always closing it.

libsumo allows one simulation per process, so a process holds at most one :class:`SumoSession` at a time.
"""

from __future__ import annotations

import contextlib
import io
import sys
from contextlib import contextmanager
from dataclasses import dataclass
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


def sumo_command(net_file: Path, step_length_s: float, seed: int, gui: "bool | GuiOptions" = False,
                 extra: list[str] | None = None, lateral_resolution_m: float = 0.8) -> list[str]:
    """The SUMO command line: sublane model on (unless ``lateral_resolution_m`` is 0), collisions warned
    and checked at junctions, no jam teleports (sumo-coupling.md 3.1), seeded. ``gui`` (True or a
    :class:`GuiOptions`): sumo-gui, started at once, with its step delay and quit-on-end."""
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
        opts = gui if isinstance(gui, GuiOptions) else GuiOptions()
        delay_ms = opts.delay_ms if opts.delay_ms is not None else 1000.0 * float(step_length_s)
        cmd += ["--start", "true", "--quit-on-end", "true" if opts.close else "false",
                "--delay", repr(float(delay_ms)), "--window-size", f"{opts.size_px[0]},{opts.size_px[1]}"]
    return cmd + list(extra or [])


@dataclass(frozen=True)
class GuiOptions:
    """How sumo-gui shows a run: ``delay_ms`` between SUMO steps [ms] (None: the step length, so the
    replay runs near real time when SUMO and the loop are faster than that); ``close``: quit sumo-gui at
    the end (False: the window stays open and the run waits until it is closed); ``view_m``: the view
    around the ego [m] across its smaller side, which the view then follows; ``size_px``: the window's
    width and height [pixels].

    sumo-gui's own default window is small (its view about 1000 x 260 pixels): "120 m around the ego"
    then shows about 450 m across and the ego is a few pixels. In 1200 x 900 (a canvas of about 1190 x 685
    pixels) the ego of 4.6 m is about 26 x 10 pixels (5.7 pixels per metre), measured under Xvfb
    (``tests/sumo/test_gui.py``)."""

    delay_ms: float | None = None
    close: bool = True
    view_m: float = 120.0
    size_px: tuple[int, int] = (1200, 900)


def display_available() -> bool:
    """Whether a GUI can open here: always on Windows and macOS, elsewhere only with DISPLAY or
    WAYLAND_DISPLAY set."""
    import os

    if sys.platform.startswith(("win", "darwin")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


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
def sumo_session(cmd: list[str], backend: str = "libsumo", keep_gui_open: bool = False):
    """Context manager yielding the started SUMO API module (``libsumo`` or ``traci``); always closes.

    With sumo-gui (``cmd[0]``): no display is one UserError at once; ``keep_gui_open`` closes the
    connection without waiting for the window (started with quit-on-end false) to be closed."""
    if backend == "libsumo":
        import libsumo as api
    elif backend == "traci":
        import traci as api
    else:
        raise UserError(f"unknown SUMO backend {backend!r}; expected 'libsumo' or 'traci'")
    err_text = ""
    gui = "sumo-gui" in Path(cmd[0]).name
    kw = {}
    if gui:
        if not display_available():
            raise UserError("--gui needs a display and none is set (DISPLAY is empty): run on a desktop, "
                            "under xvfb-run, or without --gui")
        # a fixed port: if sumo-gui dies (no usable display, bad input) traci.start gives up at once
        # instead of launching it again on 60 other ports, one second apart
        kw["port"] = sumolib.miscutils.getFreeSocketPort()
    try:
        with _captured_stderr() as cap, contextlib.redirect_stdout(io.StringIO()):  # TraCI's "Retrying"
            api.start(cmd, **kw)
    except Exception as exc:  # libsumo raises its own TraCIException / FatalTraCIError types
        err_text = cap.read()
        detail = (err_text.strip().splitlines() or [str(exc).strip() or type(exc).__name__])[0]
        raise UserError(f"{'sumo-gui' if gui else 'SUMO'} failed to start on {cmd[2]}: {detail}") from None
    proc = _gui_process(api) if gui else None
    try:
        yield api
    finally:
        try:
            if gui and keep_gui_open:  # quit-on-end false: wait until the user closes the window
                print("the sumo-gui window stays open: close it to return", file=sys.stderr, flush=True)
                api.close(True)
            else:
                api.close()
        except BaseException:
            pass
        finally:
            if proc is not None:
                reap(proc)


def _gui_process(api):
    """The sumo-gui process TraCI started (its connection holds the Popen), or None."""
    try:
        return api.getConnection()._process
    except Exception:
        return None


def reap(proc, timeout_s: float = 5.0) -> None:
    """Make sure a sumo-gui process is gone: wait for it to quit, then terminate, then kill it, so that no
    window is left behind when the command returns (a "Simulation ended" dialog would keep it alive)."""
    import subprocess

    for stop in (None, proc.terminate, proc.kill):
        if stop is not None:
            try:
                stop()
            except OSError:
                return
        try:
            proc.wait(timeout=timeout_s)
            return
        except subprocess.TimeoutExpired:
            continue
        except KeyboardInterrupt:  # Ctrl-C while waiting: stop waiting, still kill it
            continue
