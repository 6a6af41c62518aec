"""Pictures of a run (issue 27): the map view (the route coloured by e_y, the failure point) and the
animation (the ego on the map with the traffic around it and its lateral error), opened and checked."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sumo_bridge.studies.animate import EGO_COLOUR, AnimationOptions, animate_run
from sumo_bridge.studies.mapview import FAIL_COLOUR, map_run


@pytest.fixture(scope="module")
def traffic_run(tmp_path_factory):
    """6 s of the default road with 30 slower cars, the neighbours within 60 m recorded."""
    from sumo_bridge.runner import run_to_dir
    from sumo_bridge.sim.scenario import Scenario

    out = tmp_path_factory.mktemp("anim") / "run"
    run_to_dir(Scenario(duration_s=6.0, traffic=30, traffic_speed_factor=0.7, seed=1), out, plot=False,
               record_neighbours_m=60.0)
    return out


@pytest.fixture(scope="module")
def failed_run(tmp_path_factory):
    from sumo_bridge.runner import run_to_dir
    from sumo_bridge.sim.scenario import Scenario

    out = tmp_path_factory.mktemp("fail") / "run"
    summ = run_to_dir(Scenario(duration_s=20.0, traffic=0, controller="smc", config="realistic", mu=0.1,
                               speed_profile="as-stated"), out, plot=False)
    assert not summ["completed"]
    return out


def _polys(run):
    from sumo_bridge.runner import road_polygons, run_network_file

    return road_polygons(run_network_file(run))


def _colour_mask(img, hex_colour, tol=0.12):
    c = np.array([int(hex_colour[i:i + 2], 16) / 255.0 for i in (1, 3, 5)])
    return (np.abs(img[:, :, :3] - c) < tol).all(axis=2)


def _frames(path):
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return meta, [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen]


@pytest.mark.slow
def test_the_neighbours_are_recorded_around_the_ego(traffic_run):
    import pandas as pd

    nb = pd.read_csv(traffic_run / "neighbours.csv")
    ts = pd.read_csv(traffic_run / "timeseries.csv")
    assert len(nb) and "ego" not in set(nb.id)
    assert np.allclose(np.diff(np.unique(nb.t_s)) % 0.05, 0.0, atol=1e-6) or np.diff(np.unique(nb.t_s)).min() >= 0.049
    row = ts.set_index(ts.t_s.round(2))
    for _, r in nb.iterrows():  # each one within the radius of the ego (plus half a car: SUMO's front bumper)
        e = row.loc[round(r.t_s, 2)]
        assert np.hypot(r.x_m - e.x_m, r.y_m - e.y_m) <= 60.0 + r.length_m + 3.0


@pytest.mark.slow
def test_animate_writes_an_mp4_with_the_ego_at_the_centre_of_the_map(traffic_run, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    opts = AnimationOptions(fps=10.0, end_s=4.0, radius_m=80.0)  # the nearest car is 47-60 m away
    info = animate_run(traffic_run, tmp_path / "a.mp4", _polys(traffic_run), opts)
    assert info["frames"] == 41 and info["neighbours"]
    meta, frames = _frames(tmp_path / "a.mp4")
    assert tuple(meta["size"]) == (1280, 720) and len(frames) == 41 and meta["fps"] == pytest.approx(10.0)
    # the map panel spans x 1-57 %, y 6-94 % of the frame; the ego's red is at its centre in every frame
    for f in frames[::10]:
        img = f[:, : int(0.57 * 1280)] / 255.0  # the map panel (the e_y panel's cursor is red too)
        red = _colour_mask(img, EGO_COLOUR)
        ys, xs = np.nonzero(red)
        px_per_m = 0.56 * 1280 / (2 * opts.radius_m)
        assert red.sum() > 0.35 * 4.6 * 1.8 * px_per_m ** 2, "the ego is not visible"  # its outline is black
        cx, cy = xs.mean() / 1280, 1 - ys.mean() / 720
        assert abs(cx - 0.29) < 0.03 and abs(cy - 0.5) < 0.04, (cx, cy)
    # the traffic is drawn: its colour appears in some frame
    from sumo_bridge.studies.animate import TRAFFIC_COLOUR

    assert any(_colour_mask(f / 255.0, TRAFFIC_COLOUR, 0.1).sum() > 50 for f in frames)


@pytest.mark.slow
def test_animate_writes_a_gif_and_checks_its_window(traffic_run, tmp_path):
    from PIL import Image

    from sumo_bridge.errors import UserError

    info = animate_run(traffic_run, tmp_path / "a.gif", _polys(traffic_run),
                       AnimationOptions(fps=5.0, start_s=1.0, end_s=2.0, size_px=(640, 360)))
    im = Image.open(tmp_path / "a.gif")
    assert im.size == (640, 360) and im.n_frames == info["frames"] == 6
    with pytest.raises(UserError, match="holds no time of the run"):
        animate_run(traffic_run, tmp_path / "b.gif", [], AnimationOptions(start_s=50.0))
    with pytest.raises(UserError, match=".mp4 or .gif"):
        animate_run(traffic_run, tmp_path / "b.avi", [])


def test_an_mp4_without_the_video_extra_is_one_error_that_says_how(monkeypatch):
    import sys

    from sumo_bridge.errors import UserError
    from sumo_bridge.studies.animate import ffmpeg_exe

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(UserError, match=r'pip install "lateral-study\[video\]"'):
        ffmpeg_exe()


@pytest.mark.slow
def test_the_map_marks_where_a_run_failed(failed_run, tmp_path):
    import matplotlib.image as mpimg

    summ = json.loads((failed_run / "summary.json").read_text())
    out = map_run(failed_run, _polys(failed_run), tmp_path / "map.png")
    img = mpimg.imread(out)
    assert img.shape[0] >= 400 and img.shape[1] >= 900
    assert _colour_mask(img, FAIL_COLOUR, 0.06).sum() > 30, "no failure marker"
    assert summ["end_reason"] in ("left_road", "spin")
