"""Reference paths cached by content (``sumo_bridge.sumo.pathcache``): built once per content, shared by
processes through the user cache dir, and a corrupt or stale entry is rebuilt, never trusted."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from netgen import circle_arc_net
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo import network as N
from sumo_bridge.sumo import pathcache
from sumo_bridge.sumo.road import resolve_route, road_of

ROUTE = "e0,e1,e2,e3"


@pytest.fixture(scope="module")
def arc_net(tmp_path_factory):
    return circle_arc_net(tmp_path_factory.mktemp("arc"), radius_m=100.0)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty user cache dir and an empty memo for this test."""
    monkeypatch.setenv("LATERAL_STUDY_CACHE_DIR", str(tmp_path / "cache"))
    pathcache.clear_memo()
    before = dict(pathcache.STATS)
    yield tmp_path / "cache" / "paths"
    pathcache.clear_memo()
    pathcache.STATS.update(before)


def _delta(before):
    return {k: pathcache.STATS[k] - before[k] for k in before}


def _get(net_file):
    e = N.resolve_network(str(net_file))
    net = N.read_net(e.net_file)
    return pathcache.cached_route_path(e, lambda: net, resolve_route(e, ROUTE, net), None)


def _same(a, b):
    (ga, pa, ia), (gb, pb, ib) = a, b
    assert np.array_equal(pa.grid, pb.grid) and pa.ds_m == pb.ds_m and type(pa.ds_m) is type(pb.ds_m)
    assert pa.closed == pb.closed and pa.info == pb.info and np.array_equal(ia, ib)
    assert np.array_equal(ga.xy, gb.xy) and ga.lanes_in_order == gb.lanes_in_order
    assert ga.lane_ids == gb.lane_ids and ga.route_edges == gb.route_edges and ga.vclass == gb.vclass


def test_built_once_then_memo_then_disk_and_the_same_every_time(arc_net, cache):
    b = dict(pathcache.STATS)
    built = _get(arc_net)
    assert _delta(b) == {"built": 1, "disk_hits": 0, "memo_hits": 0, "rejected": 0}
    assert len(list(cache.glob("*.npz"))) == 1
    again = _get(arc_net)
    assert _delta(b)["memo_hits"] == 1 and _delta(b)["built"] == 1
    _same(built, again)
    again[1].grid[:] = 0.0  # a caller changing its copy does not change the memo
    pathcache.clear_memo()
    from_disk = _get(arc_net)
    assert _delta(b) == {"built": 1, "disk_hits": 1, "memo_hits": 1, "rejected": 0}
    _same(built, from_disk)


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage"])
def test_a_corrupt_entry_is_rebuilt_never_trusted(arc_net, cache, damage):
    good = _get(arc_net)
    (f,) = cache.glob("*.npz")
    raw = f.read_bytes()
    if damage == "truncate":
        f.write_bytes(raw[: len(raw) // 2])
    elif damage == "flip":  # one byte inside the stored grid: the zip still opens, the content hash fails
        i = raw.index(b"grid.npy") + 400
        f.write_bytes(raw[:i] + bytes([raw[i] ^ 0xFF]) + raw[i + 1:])
    else:
        f.write_text("not a cache entry")
    pathcache.clear_memo()
    b = dict(pathcache.STATS)
    rebuilt = _get(arc_net)
    assert _delta(b) == {"built": 1, "disk_hits": 0, "memo_hits": 0, "rejected": 1}
    _same(good, rebuilt)
    pathcache.clear_memo()
    _get(arc_net)  # the rewritten entry loads
    assert _delta(b)["disk_hits"] == 1


def test_an_entry_of_another_key_is_rejected(arc_net, cache):
    """A stale file under this key's name (e.g. from another network or code version) is not used."""
    e = N.resolve_network(str(arc_net))
    net = N.read_net(e.net_file)
    other = resolve_route(e, "e0,e1,e2", net)  # another route: another key and path
    pathcache.cached_route_path(e, lambda: net, other, None)
    (f_other,) = cache.glob("*.npz")
    key = pathcache.path_key(e, resolve_route(e, ROUTE, net), None, 0.25)
    f_other.rename(cache / f"{key[:32]}.npz")
    pathcache.clear_memo()
    b = dict(pathcache.STATS)
    geom, path, _ = _get(arc_net)
    assert _delta(b)["rejected"] == 1 and _delta(b)["built"] == 1
    assert tuple(geom.route_edges) == tuple(ROUTE.split(","))


def test_the_key_follows_network_route_tolerance_and_code(arc_net, cache, tmp_path, monkeypatch):
    e = N.resolve_network(str(arc_net))
    net = N.read_net(e.net_file)
    r = resolve_route(e, ROUTE, net)
    k = pathcache.path_key(e, r, None, 0.25)
    assert pathcache.path_key(e, r, None, 0.25) == k
    assert pathcache.path_key(e, r, 0.01, 0.25) != k
    assert pathcache.path_key(e, r, None, 0.5) != k
    assert pathcache.path_key(e, resolve_route(e, "e0,e1", net), None, 0.25) != k
    edited = tmp_path / "edited.net.xml"
    edited.write_bytes(arc_net.read_bytes().replace(b'speed="20.00"', b'speed="21.00"', 1))
    assert edited.read_bytes() != arc_net.read_bytes()
    e2 = N.resolve_network(str(edited))
    assert pathcache.path_key(e2, resolve_route(e2, ROUTE, N.read_net(e2.net_file)), None, 0.25) != k
    monkeypatch.setattr(pathcache, "_CODE_KEY", ["another code version"])
    assert pathcache.path_key(e, r, None, 0.25) != k


_WORKER = """
import json, sys
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.sumo import pathcache
from sumo_bridge.sumo.road import road_of
sc = Scenario(network=sys.argv[1], route=sys.argv[2], traffic=0, duration_s=1.0)
for _ in range(3):  # three runs of one worker
    road_of(sc)
print(json.dumps(pathcache.STATS))
"""


@pytest.mark.slow
def test_a_batch_worker_never_builds_a_path_twice_and_workers_share_it(arc_net, cache):
    env = dict(os.environ)

    def worker():
        r = subprocess.run([sys.executable, "-c", _WORKER, str(arc_net), ROUTE], env=env, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout.strip().splitlines()[-1])

    first = worker()
    assert first == {"built": 1, "disk_hits": 0, "memo_hits": 2, "rejected": 0}
    second = worker()  # another process (another batch worker): reads what the first wrote
    assert second == {"built": 0, "disk_hits": 1, "memo_hits": 2, "rejected": 0}


def test_road_of_is_the_same_from_the_cache(arc_net, cache):
    sc = Scenario(network=str(arc_net), route=ROUTE, traffic=0, duration_s=1.0)
    r1 = road_of(sc)
    pathcache.clear_memo()
    r2 = road_of(sc)
    assert np.array_equal(r1.path.grid, r2.path.grid) and r1.path.info == r2.path.info
    assert r1.lane_ids == r2.lane_ids and np.array_equal(r1.lane_idx, r2.lane_idx)
    assert r1.route_edges == r2.route_edges
