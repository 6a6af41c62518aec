"""The paper track: design, committed net, rebuild with real netconvert, libsumo load.

Tolerances (all measured well inside them, see networks/paper_track/README.md):
- rebuilt vs committed lane shapes: 1e-3 m per point;
- lane-0 + via-lane route polyline vs designed centreline: 5 mm max distance, both ways
  (measured about 2 um: netconvert reproduces the offset exactly);
- route polyline length vs designed arc length: 1 cm (chords are 1.5 mm shorter than the arcs).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import sumolib

from sumo_bridge.paper.track import build as ptb
from sumo_bridge.paper.track import design as ptd
from sumo_bridge.paper.track import measure as ptm
from sumo_bridge.paper.track import profiles as pp

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

NET_DIR = ptb.default_outdir()
NET_PATH = NET_DIR / "paper_track.net.xml"
KMH = 1.0 / 3.6


@pytest.fixture(scope="module")
def des() -> ptd.TrackDesign:
    return ptd.design()


@pytest.fixture(scope="module")
def committed_net():
    return sumolib.net.readNet(str(NET_PATH), withInternal=True)


@pytest.fixture(scope="module")
def measured(des):
    return ptm.measure_net(NET_PATH, des)


# --- profiles -------------------------------------------------------------------------------


def test_speed_profile_knots():
    t = np.array([0.0, 14.5, 25.0, 40.0, 50.0, 60.0, 75.0, 90.0, 19.75, 67.5])
    v_kmh = pp.profile_v_mps(t) / KMH
    np.testing.assert_allclose(v_kmh, [50, 50, 155, 155, 50, 50, 120, 120, 102.5, 85], atol=1e-9)


def test_s_ref_is_integral_of_v_and_inverts():
    t = np.linspace(-5.0, 100.0, 2001)
    s = pp.s_ref_m(t)
    # trapezoid of the piecewise-linear v on a grid that holds the knots is exact
    tf = np.unique(np.concatenate((np.linspace(0.0, 90.0, 9001), [14.5])))
    vf = pp.profile_v_mps(tf)
    s_trap = np.concatenate(([0.0], np.cumsum(0.5 * np.diff(tf) * (vf[1:] + vf[:-1]))))
    np.testing.assert_allclose(pp.s_ref_m(tf), s_trap, atol=1e-9)
    np.testing.assert_allclose(pp.t_of_s_ref_s(s), t, atol=1e-9)
    assert pp.s_ref_m(np.array([0.0]))[0] == 0.0


def test_curvature_range_and_c1(des):
    assert des.kappa_1pm.min() == pytest.approx(-0.03, abs=1e-12)
    assert des.kappa_1pm.max() == pytest.approx(0.05, abs=1e-12)
    # C1 in s: the analytic derivative matches finite differences and is continuous at every knot
    sk, _ = pp.curvature_knots_s_m()
    for s0 in sk[1:-1]:
        lo, hi = pp.track_dkappa_ds_1pm2(np.array([s0 - 1e-7, s0 + 1e-7]))
        assert abs(hi - lo) < 1e-8
    s = np.linspace(0.0, des.length_m, 200_001)
    fd = np.gradient(pp.track_kappa_1pm(s), s)
    # central differences straddling a knot see the jump in kappa'' (<= 3.2e-4 1/m^3): h * 3.2e-4 / 2
    np.testing.assert_allclose(fd, pp.track_dkappa_ds_1pm2(s), atol=5e-6)
    assert np.max(np.abs(pp.track_dkappa_ds_1pm2(s))) > 2e-3


def test_heading_is_integral_of_curvature(des):
    s = np.linspace(0.0, des.length_m, 400_001)
    k = pp.track_kappa_1pm(s)
    psi_num = np.concatenate(([0.0], np.cumsum(0.5 * np.diff(s) * (k[1:] + k[:-1]))))
    np.testing.assert_allclose(pp.track_heading_rad(s), psi_num, atol=1e-8)
    np.testing.assert_allclose(des.psi_rad, pp.track_heading_rad(des.s_m), atol=0)


def test_centreline_integration_converged(des):
    # halving every sample interval must not move any sample by more than 1e-7 m
    s2 = np.sort(np.concatenate((des.s_m, 0.5 * (des.s_m[1:] + des.s_m[:-1]))))
    x2, y2 = ptd._integrate_xy(s2, des.spec, 0.0)
    assert np.max(np.hypot(x2[::2] - des.x_m, y2[::2] - des.y_m)) < 1e-7
    # and the samples are unit-speed: chord length <= arc length, within the sagitta budget
    chord = np.hypot(np.diff(des.x_m), np.diff(des.y_m))
    ds = np.diff(des.s_m)
    assert np.all(chord <= ds + 1e-9) and np.all(ds - chord < 1e-4)


def test_sharpest_turn_window(des):
    t_sharp = des.t_ref_s[des.kappa_1pm >= 0.05 - 1e-12]
    assert t_sharp.min() == pytest.approx(52.0, abs=1e-9)
    assert t_sharp.max() == pytest.approx(58.0, abs=1e-9)
    # and it is driven at 50 km/h
    np.testing.assert_allclose(pp.profile_v_mps(t_sharp), 50 * KMH)


def test_first_turn_at_50kmh(des):
    t_turn = des.t_ref_s[np.abs(des.kappa_1pm) > 1e-12]
    first = t_turn[t_turn < 20.0]
    assert first.min() >= 5.0 and first.max() <= 14.5
    np.testing.assert_allclose(pp.profile_v_mps(first), 50 * KMH)  # errata E1


def test_edge_speeds_and_staircase(des):
    v_kmh = np.array([e.speed_kmh for e in des.edges])
    assert v_kmh.min() == pytest.approx(50.0) and v_kmh.max() == pytest.approx(155.0)
    assert np.all(np.abs(np.diff(v_kmh)) <= 5.0 + 1e-9)
    assert np.all(np.diff(v_kmh) != 0.0)  # edges split only where the limit changes
    # edges tile the track
    assert des.edges[0].s_start_m == 0.0 and des.edges[-1].s_end_m == pytest.approx(des.length_m)
    for a, b in zip(des.edges[:-1], des.edges[1:]):
        assert a.s_end_m == b.s_start_m
    # following the limits at 3 m/s^2 reproduces v(t) from above within 1.5 km/h
    s = np.arange(des.start_s_m, des.start_s_m + float(pp.s_ref_m(np.array([90.0]))[0]), 0.1)
    v = pp.limit_speed_profile_mps(s, des.edges, 3.0, 3.0)
    err = v - pp.profile_v_mps(pp.t_of_s_ref_s(s - des.start_s_m))
    assert err.min() > -1e-9 and err.max() < 1.5 * KMH


# --- the committed net ------------------------------------------------------------------------


def test_network_toml(des):
    with open(NET_DIR / "network.toml", "rb") as f:
        doc = tomllib.load(f)
    assert set(doc) == {"name", "net", "description", "licence", "source", "default_route", "routes", "path_tol_m",
                        "mu_profiles"}
    lanes = doc["mu_profiles"]["paper-cos"]["lanes"]  # test 1's friction, mu in [0.8, 1], on every route lane
    assert {f"{e}_0" for e in des.edge_ids} <= set(lanes)
    assert 0.8 - 1e-9 <= min(lanes.values()) < 0.81 and 0.99 < max(lanes.values()) <= 1.0
    assert 0 < doc["path_tol_m"] <= 0.05
    assert doc["name"] == "paper_track" and doc["net"] == "paper_track.net.xml"
    assert doc["default_route"] == "main"
    route = doc["routes"]["main"]
    assert route["edges"] == des.edge_ids
    assert route["start_s_m"] == 30.0 and route["lane"] == 0
    assert (NET_DIR / doc["net"]).is_file()


def test_committed_net_edges_and_speeds(committed_net, des):
    normal = [e.getID() for e in committed_net.getEdges(withInternal=False)]
    assert sorted(normal) == sorted(des.edge_ids)
    for k, e in enumerate(des.edges):
        edge = committed_net.getEdge(e.edge_id)
        assert edge.getLaneNumber() == 2
        for lane in edge.getLanes():
            assert lane.getSpeed() == pytest.approx(e.speed_mps, abs=1e-5)
            assert lane.getWidth() == pytest.approx(3.5)
        # lane 0's SUMO length is its designed arc length (edge `length` attribute)
        length0 = e.s_end_m - e.s_start_m
        assert edge.getLane(0).getLength() == pytest.approx(length0, abs=1e-5)
        # lane 1 is the exact parallel 3.5 m to the left: shorter by 3.5 m per radian turned left
        i0, i1 = des.edge_sample_index[k]
        dpsi = des.psi_rad[i1] - des.psi_rad[i0]
        shape1 = np.array(edge.getLane(1).getShape())
        assert np.hypot(*np.diff(shape1, axis=0).T).sum() == pytest.approx(length0 - 3.5 * dpsi, abs=1e-2)
    speeds = [committed_net.getEdge(e).getSpeed() / KMH for e in des.edge_ids]
    assert min(speeds) == pytest.approx(50.0, abs=1e-4) and max(speeds) == pytest.approx(155.0, abs=1e-4)


def test_route_centreline_matches_design(measured, des):
    assert measured["max_dev_m"] < 5e-3
    assert measured["start_offset_m"] < 1e-3 and measured["end_offset_m"] < 1e-3
    assert measured["route_length_m"] == pytest.approx(des.length_m, abs=1e-2)
    # one straight internal lane per split node, SUMO's minimum length 0.1 m, no turn-speed limit
    internal = measured["internal_lengths_m"]
    assert len(internal) == len(des.edges) - 1
    np.testing.assert_allclose(internal, 0.1, atol=1e-6)
    assert measured["sumo_length_m"] == pytest.approx(des.length_m + 0.1 * len(internal), abs=1e-2)


def test_internal_lanes_keep_the_speed(committed_net, des):
    for a, b in zip(des.edges[:-1], des.edges[1:]):
        edge = committed_net.getEdge(a.edge_id)
        conns = edge.getOutgoing()[committed_net.getEdge(b.edge_id)]
        pairs = sorted((c.getFromLane().getIndex(), c.getToLane().getIndex()) for c in conns)
        assert pairs == [(0, 0), (1, 1)]
        for c in conns:
            via = committed_net.getLane(c.getViaLaneID())
            assert via.getSpeed() == pytest.approx(max(a.speed_mps, b.speed_mps), abs=1e-5)


def _lane_shapes(net) -> dict[str, tuple[float, np.ndarray]]:
    out = {}
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            out[lane.getID()] = (lane.getSpeed(), np.array(lane.getShape(), dtype=float))
    return out


def test_rebuild_matches_committed(tmp_path, committed_net):
    net_path = ptb.build(tmp_path)
    assert (tmp_path / "network.toml").read_text() == (NET_DIR / "network.toml").read_text()
    rebuilt = _lane_shapes(sumolib.net.readNet(str(net_path), withInternal=True))
    committed = _lane_shapes(committed_net)
    assert rebuilt.keys() == committed.keys()
    for lane_id, (speed, shape) in committed.items():
        speed2, shape2 = rebuilt[lane_id]
        assert speed2 == pytest.approx(speed, abs=1e-6), lane_id
        assert shape2.shape == shape.shape, lane_id
        assert np.max(np.abs(shape2 - shape)) < 1e-3, lane_id
    # netconvert's date stamp is stripped, so the header is stable too
    assert "generated on" not in net_path.read_text(encoding="utf-8")[:500]


def test_libsumo_loads_and_drives_the_route():
    # libsumo allows one simulation per process: run it in a fresh interpreter
    code = textwrap.dedent(
        f"""
        try:
            import tomllib
        except ModuleNotFoundError:
            import tomli as tomllib
        import libsumo, sumolib
        with open({str(NET_DIR / "network.toml")!r}, "rb") as f:
            edges = tomllib.load(f)["routes"]["main"]["edges"]
        libsumo.start([sumolib.checkBinary("sumo"), "-n", {str(NET_PATH)!r}, "--no-step-log", "true"])
        try:
            ids = [e for e in libsumo.edge.getIDList() if not e.startswith(":")]
            assert sorted(ids) == sorted(edges), ids
            libsumo.route.add("main", edges)
            libsumo.vehicle.add("probe", "main", departSpeed="max")
            arrived = 0
            for _ in range(400):
                libsumo.simulationStep()
                arrived += libsumo.simulation.getArrivedNumber()
                if arrived:
                    break
            assert arrived == 1, "probe did not reach the end of the route"
        finally:
            libsumo.close()
        print("ok")
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")


@pytest.mark.slow
def test_networks_build_prints_the_measured_figures(tmp_path):
    """``lateral-study networks build paper_track`` writes the catalogue's files, byte for byte, and prints
    the measured figures networks/paper_track/README.md quotes (the one way to rebuild the track)."""
    out = tmp_path / "pt"
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "networks", "build", "paper_track", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert lines[0] == f"wrote {out / 'paper_track.net.xml'}"
    des = ptd.design()
    assert lines[1:] == ptm.summary_lines(des, ptm.measure_net(NET_PATH, des))
    assert any(line.startswith("max |lane0 route - design| ") and line.endswith(" mm") for line in lines)
    for name in ("network.toml", "paper_track.nod.xml", "paper_track.edg.xml", "paper_track.net.xml"):
        assert (out / name).read_bytes() == (NET_DIR / name).read_bytes(), name
