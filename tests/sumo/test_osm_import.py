"""OSM details (issue 17): edge ids that start with '-' on the command line, and the import's warnings
summarised in one line (count and kinds), all of them with --verbose. Real netconvert."""

from __future__ import annotations

import pytest
import subprocess
import sys
from pathlib import Path

from netgen import write_net
from sumo_bridge.sumo.osm import summarise_warnings, warning_counts

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent))
from test_real_networks import _curvy_road, _osm  # noqa: E402


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sumo_bridge.cli", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


@pytest.mark.slow
def test_edge_ids_starting_with_a_dash_are_accepted(tmp_path):
    """OSM ids of ways drawn against their direction start with '-': ``--route -1,-2`` works as written."""
    net = write_net(tmp_path, "dash", {"a": (0.0, 0.0), "b": (400.0, 0.0), "c": (800.0, 0.0)},
                    [dict(id="-1", **{"from": "a"}, to="b", numLanes=1, speed=15),
                     dict(id="-2#0", **{"from": "b"}, to="c", numLanes=1, speed=15)])
    r = _cli("networks", "show", str(net), "--route", "-1,-2#0", "--no-plot")
    assert r.returncode == 0, r.stderr
    assert "edges: -1,-2#0" in r.stdout
    r = _cli("run", "--network", str(net), "--route", "-1,-2#0", "--duration", "2", "--traffic", "1", "--no-plot",
             "--quiet", "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr
    r = _cli("run", "--network", str(net), "--route", "-9", "--duration", "1", "--out", str(tmp_path / "bad"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "'-9'" in r.stderr  # the id, not an option


def test_netconvert_totals_replace_the_messages_they_cover():
    msgs = [f"Speed of turning connection 'a{i}_0->b_0' reduced by 7{i}.0 due to turning radius of 9.{i} "
            f"(length=1{i}.0, angle=8{i}.0)." for i in range(5)]
    msgs += ["16 total messages of type: Speed of % connection '%' reduced by % due to turning radius of % "
             "(length=%, angle=%).", "Cannot revise pt stop localization for pt line '4457868', which consist of "
             "one way only. Ignoring!"]
    counts = warning_counts(msgs)
    assert sum(counts.values()) == 17 and len(counts) == 2
    line = summarise_warnings(msgs)
    assert line.startswith("OSM import: 17 warnings of 2 kinds (16 x Speed of % connection") and "\n" not in line
    assert summarise_warnings([]) == ""


@pytest.mark.slow
def test_osm_import_warnings_in_one_line_and_all_with_verbose(tmp_path):
    """A way of an unknown road type is dropped by netconvert without a word (here a tunnel): the run
    says so in one warning line, and --verbose lists each."""
    osm = _osm(tmp_path / "unknown.osm", [({"highway": "primary", "oneway": "yes"}, _curvy_road()),
                                          ({"highway": "road", "tunnel": "yes"}, [(0.0, 60.0), (120.0, 60.0)]),
                                          ({"highway": "strangeway"}, [(0.0, 90.0), (120.0, 90.0)])])
    base = ("run", "--network", str(osm), "--route", "auto", "--duration", "2", "--traffic", "0", "--no-plot",
            "--quiet", "--out", str(tmp_path / "run"))
    r = _cli(*base)
    assert r.returncode == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: OSM import")]
    assert len(warn) == 1 and "2 warnings of 2 kinds" in warn[0], r.stderr
    assert "unknown road type" in warn[0] and "(a tunnel)" in warn[0]
    r = _cli(*base, "--verbose", "--overwrite")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("warning: OSM import: way")]
    assert len(lines) == 2
    assert any("'highway=road' dropped (a tunnel)" in ln for ln in lines)
    assert any("'highway=strangeway' dropped" in ln for ln in lines)
    r = _cli("networks", "show", str(osm), "--route", "auto", "--no-plot")
    assert r.returncode == 0 and "OSM import: 2 warnings" in r.stdout
