"""``run``'s sumo-gui options: watch a run in sumo-gui (through TraCI), in a window of a size a user can
watch, closed at the end unless asked to stay open."""

from __future__ import annotations

from ..errors import UserError


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().replace(",", "x").split("x"))
    except ValueError:
        raise UserError(f"--gui-size expects WIDTHxHEIGHT in pixels, e.g. 1200x900, got {text!r}") from None
    if not (320 <= w <= 10000 and 240 <= h <= 10000):
        raise UserError(f"--gui-size {w}x{h}: expected at least 320x240 pixels")
    return w, h


def add_gui_args(p) -> None:
    g = p.add_argument_group("sumo-gui")
    g.add_argument("--gui", action="store_true",
                   help="watch in sumo-gui (runs through TraCI): the view follows the ego, near real time; the "
                        "window closes when the run ends (--gui-keep-open keeps it)")
    g.add_argument("--gui-delay", type=float, dest="gui_delay_ms", metavar="MS",
                   help="sumo-gui's delay between SUMO steps [ms] (default: the step length, near real time; 0 = "
                        "as fast as it goes)")
    g.add_argument("--gui-size", type=_size, dest="gui_size", metavar="WxH",
                   help="sumo-gui's window size in pixels (default 1200x900: the ego about 26 x 10 pixels in the "
                        "120 m view)")
    g.add_argument("--gui-keep-open", action="store_true",
                   help="keep the window open when the run ends; the command returns when you close it")
    g.add_argument("--gui-close", action="store_true", help="close sumo-gui when the run ends (the default)")


def resolve_gui(a) -> None:
    """--gui implies the TraCI backend (libsumo has no GUI); the other --gui-* options need --gui.
    ``a.gui`` becomes False or the sumo-gui options."""
    given = [o for o, v in (("--gui-delay", a.gui_delay_ms is not None), ("--gui-size", a.gui_size is not None),
                            ("--gui-keep-open", a.gui_keep_open), ("--gui-close", a.gui_close)) if v]
    if not a.gui:
        if given:
            raise UserError(f"{', '.join(given)} need{'s' if len(given) == 1 else ''} --gui")
        a.backend = a.backend or "libsumo"
        return
    if a.gui_keep_open and a.gui_close:
        raise UserError("--gui-keep-open and --gui-close contradict each other: give one")
    if a.backend not in (None, "traci"):
        raise UserError(f"--gui runs through TraCI; --backend {a.backend} has no GUI (drop --backend)")
    if a.gui_delay_ms is not None and not (a.gui_delay_ms >= 0 and a.gui_delay_ms < 1e6):
        raise UserError(f"--gui-delay must be a delay in ms >= 0, got {a.gui_delay_ms:g}")
    from ..sumo.session import GuiOptions, display_available

    if not display_available():  # before anything is built: fail at once
        raise UserError("--gui needs a display and none is set (DISPLAY is empty): run on a desktop, under "
                        "xvfb-run (Debian: apt-get install xvfb), or without --gui")
    a.backend = "traci"
    kw = {"size_px": a.gui_size} if a.gui_size is not None else {}
    a.gui = GuiOptions(delay_ms=a.gui_delay_ms, close=not a.gui_keep_open, **kw)
