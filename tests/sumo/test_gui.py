"""sumo-gui seen in CI: under a virtual display (Xvfb, Debian's ``xvfb``, which ``.ci/run`` installs), the
view follows the ego, centred and large enough to see, in a window of the default size; ``--gui`` closes
the window at the end unless asked to keep it open, and never leaves a process behind."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from netgen import straight_net

XVFB_MISSING = ("Xvfb is not installed, so sumo-gui has no display here (Debian/Ubuntu: apt-get install xvfb; "
                ".ci/run installs it)")


def _start_xvfb():
    """An Xvfb server on a display number it picks itself (-displayfd: no clash with parallel runs)."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip(XVFB_MISSING)
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1600x1200x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    got = b""
    deadline = time.monotonic() + 30.0
    while not got.endswith(b"\n") and time.monotonic() < deadline:
        chunk = os.read(r, 16)
        if not chunk:
            break
        got += chunk
    os.close(r)
    if not got.strip():
        proc.kill()
        pytest.fail("Xvfb did not start")
    return proc, f":{got.decode().strip()}"


@pytest.fixture(scope="module")
def display():
    proc, name = _start_xvfb()
    yield name
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


@pytest.fixture()
def on_display(display, monkeypatch):
    monkeypatch.setenv("DISPLAY", display)
    return display


@pytest.fixture(scope="module")
def road(tmp_path_factory):
    return straight_net(tmp_path_factory.mktemp("guiroad"), length_m=600.0, n_edges=2)


def sumo_gui_pids(display: str) -> list[int]:
    """sumo-gui processes running on ``display`` (read from /proc: their command line and environment)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes()
            if b"sumo-gui" not in cmd:
                continue
            env = (d / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"DISPLAY={display}".encode() in env:
            out.append(int(d.name))
    return out


def _red_box(path: Path):
    """The bounding box (x0, x1, y0, y1) and pixel count of the ego's colour (255/40/40) in a screenshot,
    and the image's (height, width)."""
    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(path)[:, :, :3]
    red = (img[:, :, 0] > 0.8) & (img[:, :, 1] < 0.35) & (img[:, :, 2] < 0.35)
    ys, xs = np.nonzero(red)
    box = (xs.min(), xs.max(), ys.min(), ys.max()) if len(xs) else None
    return box, int(red.sum()), red.shape


def _readable_png(path: Path, timeout_s: float) -> bool:
    """Wait until sumo-gui has written the screenshot (it draws it in its own thread, later under load)."""
    import matplotlib.image as mpimg

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.is_file() and path.stat().st_size > 0:
            try:
                mpimg.imread(path)
                return True
            except Exception:  # half written
                pass
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_the_view_follows_the_ego_centred_and_large_enough_to_see(on_display, road, tmp_path):
    """The default window (1200 x 900) with the default view (120 m across its height): a screenshot of the
    view (at its own size) has the ego at its centre, about as large as 120 m across the view's height
    makes a 4.6 m car."""
    from sumo_bridge.runner import prepare
    from sumo_bridge.sim.loop import run_episode
    from sumo_bridge.sim.scenario import Scenario
    from sumo_bridge.sumo.backend import SumoBackend
    from sumo_bridge.sumo.session import GuiOptions

    shot = tmp_path / "shot.png"
    written = []

    class Shooting(SumoBackend):  # a real sumo-gui, one screenshot of the view after 1.5 s
        n = 0

        def step(self, t_s, pose, vx_mps, s_m):
            ctx = super().step(t_s, pose, vx_mps, s_m)
            self.n += 1
            if self.n == 150:  # at the view's own size
                self.api.gui.screenshot(self.api.gui.DEFAULT_VIEW, str(shot))
            if self.n == 151:  # sumo-gui takes it after the next SUMO step, in its own thread: wait for it
                written.append(_readable_png(shot, 60.0))
            return ctx

    sc = Scenario(network=str(road), route="e0,e1", duration_s=2.0, traffic=0)
    opts = GuiOptions(delay_ms=0.0)
    assert opts.size_px == (1200, 900) and opts.close  # the defaults under test
    be = Shooting("traci", gui=opts)
    rows, summ = run_episode(prepare(sc), be)
    assert summ.completed, summ.failure_reason
    assert written == [True], "sumo-gui wrote no screenshot within 60 s"
    box, n_red, (h, w) = _red_box(shot)
    assert w >= 1100 and h >= 600, f"the view is {w} x {h} pixels, not the 1200 x 900 window's"
    assert box is not None, "the ego is not in view"
    px_per_m = h / opts.view_m
    length_px = max(box[1] - box[0], box[3] - box[2]) + 1
    assert length_px >= 0.7 * 4.6 * px_per_m and length_px >= 20, (length_px, px_per_m)
    assert n_red >= 100, f"only {n_red} pixels of the ego"
    cx, cy = 0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3])
    assert abs(cx - w / 2) < 0.05 * w and abs(cy - h / 2) < 0.05 * h, ((cx, cy), (w, h))


def _cli(args, display, timeout=300, **kw):
    env = {**os.environ, "DISPLAY": display}
    return subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


@pytest.mark.slow
def test_gui_run_closes_the_window_and_leaves_no_process(display, road, tmp_path):
    p = _cli(["run", "--gui", "--gui-delay", "0", "--network", str(road), "--route", "e0,e1", "--duration", "2",
              "--traffic", "0", "--no-plot", "--quiet", "--out", str(tmp_path / "r")], display)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "completed" in out
    time.sleep(0.2)
    assert sumo_gui_pids(display) == [], "sumo-gui is still running after the command returned"


@pytest.mark.slow
def test_gui_keep_open_waits_for_the_window_and_leaves_no_process(display, road, tmp_path):
    """--gui-keep-open: the run ends, the window stays, the command waits; when the window goes (here: its
    process is ended, as closing it does) the command returns with the run written."""
    err_file = tmp_path / "stderr.txt"
    with err_file.open("w") as err_fh:
        p = subprocess.Popen([sys.executable, "-m", "sumo_bridge.cli", "run", "--gui", "--gui-keep-open",
                              "--gui-delay", "0", "--network", str(road), "--route", "e0,e1", "--duration", "2",
                              "--traffic", "0", "--no-plot", "--quiet", "--out", str(tmp_path / "r")],
                             env={**os.environ, "DISPLAY": display}, stdout=subprocess.PIPE, stderr=err_fh,
                             text=True)
        deadline = time.monotonic() + 300  # the run has ended when the command says it waits for the window
        while "stays open" not in err_file.read_text() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert "stays open" in err_file.read_text(), err_file.read_text()
        time.sleep(2.0)
        assert p.poll() is None, "the command returned although the window was to stay open"
        pids = sumo_gui_pids(display)
        assert len(pids) == 1
        os.kill(pids[0], 15)
        out, _ = p.communicate(timeout=60)
    assert p.returncode == 0, err_file.read_text()
    assert "completed" in out
    assert sumo_gui_pids(display) == []
    assert (tmp_path / "r" / "summary.json").is_file()
