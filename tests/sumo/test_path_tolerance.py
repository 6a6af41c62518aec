"""The reference path's distance from SUMO's lane centres is reported as it is (issue 24): the smoothing's
tolerance (0.2 m on a network given by path) is relaxed where a sharp step would leave a radius under the
network's minimum, and then the path lies farther from the lane centres than the documented tolerance.
A run says so in a warning and `networks show` measures it against SUMO's own lane centres."""

from __future__ import annotations

import subprocess

import pytest
import sumolib

from sumo_bridge import runner
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo import geometry as G
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo.road import resolve_route


def _net(folder, w1: float):
    """e0 (one 3 m lane) then e1 (one lane of width w1, on the same right road edge): where the widths
    differ the lane centres step sideways by (w1 - 3) / 2 over netconvert's junction lane."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "w.nod.xml").write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="200" y="0"/>'
                                      '<node id="c" x="400" y="0"/></nodes>')
    (folder / "w.edg.xml").write_text(
        '<edges><edge id="e0" from="a" to="b" numLanes="1" speed="20" width="3.0"/>'
        f'<edge id="e1" from="b" to="c" numLanes="1" speed="20" width="{w1}"/></edges>')
    subprocess.run([sumolib.checkBinary("netconvert"), "-n", "w.nod.xml", "-e", "w.edg.xml", "-o", "w.net.xml",
                    "--no-turnarounds", "true"], cwd=folder, check=True, capture_output=True)
    return folder / "w.net.xml"


def _relaxed(setup):
    return [w for w in setup.warnings if w.startswith("reference path up to")]


@pytest.mark.slow
def test_a_relaxed_tolerance_is_a_warning_with_the_distance(tmp_path):
    net = _net(tmp_path / "step", 9.0)  # a 3 m sideways step over 3 m: no 8 m radius within 0.2 m
    setup = runner.prepare(Scenario(network=str(net), route="e0,e1", duration_s=5.0, traffic=0))
    (w,) = _relaxed(setup)
    inf = setup.path.info
    assert inf["tol_relaxed"] and inf["tol_requested_m"] == pytest.approx(0.2)
    assert f"up to {inf['smoothing_max_dev_m']:.2f} m" in w and inf["smoothing_max_dev_m"] > 0.5
    e = N.resolve_network(str(net))
    nn = N.read_net(e.net_file)
    geom, path, _ = G.route_path(e, nn, resolve_route(e, "e0,e1", nn))
    assert G.lane_centre_deviation_m(nn, geom, path) == pytest.approx(inf["smoothing_max_dev_m"], abs=0.05)


def test_a_path_within_its_tolerance_says_nothing(tmp_path):
    net = _net(tmp_path / "same", 3.0)
    setup = runner.prepare(Scenario(network=str(net), route="e0,e1", duration_s=5.0, traffic=0))
    assert not _relaxed(setup) and not setup.path.info["tol_relaxed"]
