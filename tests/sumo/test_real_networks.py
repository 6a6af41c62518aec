"""Real road geometry (issue 6): the Spreewaldring from the eclipse-sumo wheel, OSM import, auto routes,
and one-line errors. Real SUMO and netconvert, no mocks."""

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from sumo_bridge.sumo import autoroute
from sumo_bridge.sumo import geometry as G
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo.road import resolve_route
from sumo_bridge.sumo.osm import cached_net_path
from sumo_bridge.runner import run_to_dir
from sumo_bridge.errors import UserError
from sumo_bridge.sim.scenario import Scenario
from vehiclemodel.path import PathCol
from vehiclemodel.polyline import dedupe_polyline, polyline_distance

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def ring():
    e = N.resolve_network("spreewaldring")
    return e, N.read_net(e.net_file)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", *args], capture_output=True, text=True,
                          cwd=cwd or REPO, timeout=120)


def _osm(path, ways, lat0=52.0, lon0=13.0):
    """Write an OSM extract: ``ways`` = [(tag dict, [(x_m, y_m), ...]), ...] in a local metric frame."""
    m_lat = 111_320.0
    m_lon = 111_320.0 * math.cos(math.radians(lat0))
    nodes, wxml, nid = [], [], 1
    for k, (tags, pts) in enumerate(ways):
        refs = []
        for x, y in pts:
            nodes.append(f' <node id="{nid}" version="1" lat="{lat0 + y / m_lat:.8f}" lon="{lon0 + x / m_lon:.8f}"/>')
            refs.append(nid)
            nid += 1
        body = "".join(f'  <nd ref="{r}"/>\n' for r in refs) + "".join(
            f'  <tag k="{a}" v="{b}"/>\n' for a, b in tags.items())
        wxml.append(f' <way id="{100 + k}" version="1">\n{body} </way>')
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6" generator="test">\n'
                    + "\n".join(nodes + wxml) + "\n</osm>\n")
    return path


def _curvy_road():
    """A 200 m straight, a 90 degree bend of radius 40 m sampled every ~10 m (sparse, as OSM is), 300 m on."""
    pts = [(x, 0.0) for x in np.arange(0.0, 200.0, 25.0)]
    for a in np.linspace(0.0, math.pi / 2, 7):
        pts.append((200.0 + 40.0 * math.sin(a), 40.0 - 40.0 * math.cos(a)))
    pts += [(240.0, 40.0 + y) for y in np.arange(25.0, 325.0, 25.0)]
    return pts


def test_spreewaldring_is_referenced_from_the_wheel_with_licence(ring):
    e, _ = ring
    assert "site-packages" in str(e.net_file) and e.net_file.is_file()
    assert e.osm_file.is_file() and "odbl" in e.osm_file.read_text()[:600].lower()
    assert not list((N.NETWORKS_DIR / "spreewaldring").glob("*.xml")), "the network files are not copied"
    r = _cli("networks", "list")
    assert r.returncode == 0
    block = r.stdout[r.stdout.index("spreewaldring"):]
    assert "ODbL" in block and "source:" in block and "paper_track" in r.stdout


def test_spreewaldring_path_within_tolerance_and_no_curvature_spikes(ring):
    e, net = ring
    rs = resolve_route(e, "circuit", net)
    geom, path, _ = G.route_path(e, net, rs)
    assert path.closed and path.info["smoothing_max_dev_m"] <= e.path_tol_m + 1e-9
    # independent check: every path point within the tolerance of SUMO's lane-centre polyline
    raw = dedupe_polyline(np.vstack([geom.xy, geom.xy[:1]]), 0.05)
    d = polyline_distance(raw[:, 0], raw[:, 1], path.col(PathCol.X_M), path.col(PathCol.Y_M))
    assert d.max() <= e.path_tol_m + 1e-3
    k = np.abs(path.col(PathCol.KAPPA_1PM))
    r_real = path.info["real_min_radius_m"]  # tightest corner of the circuit over 10 m chords
    assert 5.0 < r_real < 12.0
    assert k.max() <= 1.0 / r_real, f"smoothed radius {1 / k.max():.2f} m under the real {r_real:.2f} m"
    # bounded, spike-free: curvature changes at most ~0.1 1/m per metre and integrates to one full turn
    assert np.abs(path.col(PathCol.DKAPPA_DS_1PM2)).max() < 0.1
    assert abs(abs(np.sum(path.col(PathCol.KAPPA_1PM)) * path.ds_m) - 2 * math.pi) < 0.05
    assert 2400.0 < path.length_m < 2700.0


def test_spreewaldring_curvature_has_no_vertex_scale_oscillation(ring):
    """The smoothed curvature varies on the scale of the corners, not of the OSM vertices (~8-10 m apart on
    the corners): no staircase with a step per vertex, no d kappa/ds spikes (issue 6, kappa staircase)."""
    e, net = ring
    _, path, _ = G.route_path(e, net, resolve_route(e, "auto", net))
    assert path.info["smoother"] == "corridor"
    assert path.info["smoothing_max_dev_m"] <= e.path_tol_m + 1e-9
    k = path.col(PathCol.KAPPA_1PM)
    k_real = 1.0 / path.info["real_min_radius_m"]  # tightest real corner, 10 m chords
    assert np.abs(k).max() <= k_real
    # the polyline holds no curvature information below its vertex spacing (~10 m): reaching even the
    # tightest real curvature from a straight in less than one spacing would be an artefact
    # (measured 0.008 1/m^2; the vertex-following smoother had 0.027)
    dk = path.col(PathCol.DKAPPA_DS_1PM2)
    assert np.abs(dk).max() < k_real / 10.0
    # total variation of kappa: one rise and fall per corner. Averaging kappa over 20 m (two vertex
    # spacings) removes vertex-scale oscillation but keeps corner-scale variation, so the two total
    # variations agree for a smooth path (measured ratio 1.2, 0.57 vs 0.48 1/m per km) and differ by the
    # staircase for a vertex-following one (ratio 3.4, 2.46 vs 0.72 1/m per km)
    w = int(round(20.0 / path.ds_m))
    k_bar = np.convolve(np.r_[k[-w:], k, k[:w]], np.ones(w) / w, mode="same")[w:-w]
    tv = lambda a: float(np.abs(np.diff(np.r_[a, a[:1]])).sum()) / path.length_m * 1000.0  # noqa: E731
    assert tv(k) == pytest.approx(path.info["kappa_tv_per_km"], rel=1e-6)
    assert tv(k) < 1.5 * tv(k_bar) and tv(k) < 0.8
    assert np.abs(k - k_bar).max() < 0.03  # the old staircase: 0.07 1/m


def test_auto_route_is_connected_and_drivable_in_sumo(ring, tmp_path):
    e, net = ring
    rs = resolve_route(e, "auto", net)
    assert len(rs.edges) >= 2 and rs.closed
    for a, b in zip(rs.edges, rs.edges[1:] + rs.edges[:1]):
        assert net.getEdge(b) in net.getEdge(a).getOutgoing(), (a, b)
    _, path, _ = G.route_path(e, net, rs)
    assert path.length_m >= autoroute.AUTO_MIN_LENGTH_M and path.info["min_radius_m"] >= 6.0
    # start 60 m before the tightest corner so the short run drives through it
    s_k = float(path.s_m[np.argmax(np.abs(path.col(PathCol.KAPPA_1PM)))])
    sc = Scenario(network="spreewaldring", route="auto", controller="smc", duration_s=10.0, traffic=3)
    from sumo_bridge.sumo.backend import SumoBackend
    from sumo_bridge.runner import prepare
    from sumo_bridge.sim.loop import run_episode

    setup = prepare(sc)
    setup = dataclasses.replace(setup, road=dataclasses.replace(setup.road, start_s_m=max(s_k - 60.0, 0.0)))
    rows, summ = run_episode(setup, SumoBackend())
    assert summ.completed, summ
    assert summ.max_sumo_drift_m < 0.01 and summ.n_drift_over_1cm == 0
    assert summ.max_abs_e_y_m < 1.0
    assert len(setup.route_edges) > len(rs.edges)  # the circuit repeated for SUMO


@pytest.mark.slow
def test_tiny_osm_extract_imports_caches_and_runs(tmp_path):
    osm = _osm(tmp_path / "bend.osm", [({"highway": "primary", "oneway": "yes", "maxspeed": "70"}, _curvy_road())])
    r = _cli("networks", "show", str(osm), "--route", "auto", "--out", str(tmp_path / "show.png"))
    assert r.returncode == 0, r.stderr
    assert "radius" in r.stdout and "deviation" in r.stdout and (tmp_path / "show.png").is_file()
    net_file = cached_net_path(osm)
    assert net_file.parent == tmp_path and net_file.is_file()
    mtime = net_file.stat().st_mtime_ns
    summ = run_to_dir(Scenario(network=str(osm), route="auto", duration_s=6.0, traffic=2), tmp_path / "run", plot=False)
    assert net_file.stat().st_mtime_ns == mtime, "the cached import is reused"
    assert summ["completed"] and summ["max_sumo_drift_m"] < 0.01
    assert summ["path_smoothing_max_dev_m"] <= 0.2 + 1e-9  # a 40 m bend needs no relaxed tolerance


def test_osm_import_caches_in_user_folder_when_input_folder_read_only(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    osm = _osm(ro / "bend.osm", [({"highway": "primary"}, _curvy_road())])
    os.chmod(ro, 0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        e = N.resolve_network(str(osm))
        assert str(e.net_file).startswith(str(tmp_path / "cache")) and e.net_file.is_file()
    finally:
        os.chmod(ro, 0o755)


def _bad_inputs(tmp):
    bad_osm = tmp / "bad.osm"
    bad_osm.write_text('<osm version="0.6"><node id="1" lat="52.0" lon=')
    bad_net = tmp / "bad.net.xml"
    bad_net.write_text('<net version="1.20"><edge id="a" from="x" to=')
    short = _osm(tmp / "short.osm", [({"highway": "residential"}, [(0.0, 0.0), (40.0, 0.0), (80.0, 5.0)])])
    return {"malformed osm": bad_osm, "malformed net": bad_net, "missing": tmp / "nope.net.xml",
            "missing osm": tmp / "nope.osm", "no drivable route": short}


@pytest.mark.slow
@pytest.mark.parametrize("case", ["malformed osm", "malformed net", "missing", "missing osm", "no drivable route"])
def test_bad_network_is_one_error_line(case, tmp_path):
    net = _bad_inputs(tmp_path)[case]
    r = _cli("run", "--network", str(net), "--route", "auto", "--duration", "1", "--no-plot", "--quiet",
             "--out", str(tmp_path / "out"))
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr


def test_route_errors_name_the_edge(ring):
    e, net = ring
    with pytest.raises(UserError, match="nope"):
        G.route_geometry(net, resolve_route(e, "172927073#3,nope", net))
    with pytest.raises(UserError, match="172927499#0"):
        G.route_geometry(net, resolve_route(e, "172927073#3,172927499#0", net))
