"""Reference paths cached by content, on disk and in the process.

Building a route's reference path (:func:`.geometry.route_path`: the lane shapes joined and smoothed by
:func:`vehiclemodel.smoother.build_path`) costs 0.5-1.6 s, more than a short run. The result depends only on

- the network file's bytes (sha256),
- the route (edges, laps, closed), the tolerance asked for, the catalogue entry's tolerance policy
  (``path_tol_m``, ``min_radius_m``, ``max_tol_m``) and the grid step ``ds_m``,
- the code that builds it: the sources of ``vehiclemodel`` and ``sumo_bridge/sumo`` (:data:`CODE_ROOTS`),

so :func:`cached_route_path` keys on a hash of all of them and keeps the result in
``<user cache dir>/paths/<key>.npz`` (no pickle: arrays and one JSON text), shared by every process of the
user (batch workers included), and in a per-process memo. An entry is trusted only if it loads, carries
its own key and format and its content hash matches; anything else (a truncated write, a flipped byte, an
entry of another key) is rebuilt and rewritten. Writes are atomic (temporary file, then rename).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from vehiclemodel import jitcache as lateral_cache
from vehiclemodel.path import ReferencePath

from ..sim.results import atomic_write_bytes

FORMAT = 1
CODE_ROOTS = ("vehiclemodel", "sumo_bridge/sumo")

_MEMO: dict[str, tuple] = {}
_FILE_DIGEST: dict[tuple, str] = {}
_CODE_KEY: list[str] = []
STATS = {"built": 0, "disk_hits": 0, "memo_hits": 0, "rejected": 0}
"""Counters of this process (tests and the bench read them): paths built, loaded from disk, reused from
the memo, and disk entries rejected (corrupt or stale) and rebuilt."""


def _file_digest(path: Path) -> str:
    st = path.stat()
    k = (str(path), st.st_mtime_ns, st.st_size)
    if k not in _FILE_DIGEST:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        _FILE_DIGEST[k] = h.hexdigest()
    return _FILE_DIGEST[k]


def _code_key() -> str:
    if not _CODE_KEY:
        _CODE_KEY.append(lateral_cache.source_key(CODE_ROOTS))
    return _CODE_KEY[0]


def path_key(entry, rspec, tol_m, ds_m) -> str:
    """The content key of a route's reference path.

    Parameters
    ----------
    entry : NetworkEntry
        The network (its net file's bytes and tolerance policy are hashed).
    rspec : RouteSpec
        The route.
    tol_m : float or None
        The binding tolerance asked for [m], or None (the entry's policy).
    ds_m : float
        Grid spacing [m].

    Returns
    -------
    str
        Hex sha256 over those and the code that builds the path (:data:`CODE_ROOTS`).
    """
    parts = {
        "format": FORMAT,
        "net_sha256": _file_digest(Path(entry.net_file)),
        "edges": list(rspec.edges), "laps": int(rspec.laps), "closed": bool(rspec.closed),
        "tol_m": None if tol_m is None else float(tol_m), "ds_m": float(ds_m),
        "entry_tol_m": float(entry.path_tol_m),
        "min_radius_m": None if entry.min_radius_m is None else float(entry.min_radius_m),
        "max_tol_m": None if entry.max_tol_m is None else float(entry.max_tol_m),
        "code": _code_key(),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def cache_dir() -> Path | None:
    """The folder of the on-disk path cache, ``<user cache dir>/paths`` (None if no cache folder is
    writable)."""
    d = lateral_cache.user_cache_dir()
    return None if d is None else d / "paths"


_GEOM_LISTS = ("lane_ids", "edge_ids", "route_edges", "lanes_in_order")
_GEOM_ARRAYS = ("xy", "lane_speed_mps", "lane_width_m")


def _digest(meta_text: str, arrays: dict) -> str:
    h = hashlib.sha256(meta_text.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _pack(key: str, geom, path: ReferencePath, lane_idx: np.ndarray) -> dict:
    meta = {"format": FORMAT, "key": key, "closed": bool(path.closed), "info": path.info,
            "geom": {**{k: list(getattr(geom, k)) for k in _GEOM_LISTS}, "closed": bool(geom.closed),
                     "laps": int(geom.laps), "vclass": str(geom.vclass)}}
    meta_text = json.dumps(meta)
    arrays = {"grid": path.grid, "ds_m": np.array(path.ds_m, dtype=np.float64),
              "lane_idx": np.asarray(lane_idx), **{f"geom_{k}": getattr(geom, k) for k in _GEOM_ARRAYS}}
    return {"meta": np.array(meta_text), "digest": np.array(_digest(meta_text, arrays)), **arrays}


def _unpack(key: str, data) -> tuple:
    from .geometry import RouteGeometry

    meta_text = str(data["meta"][()])
    arrays = {k: data[k] for k in data.files if k not in ("meta", "digest")}
    if str(data["digest"][()]) != _digest(meta_text, arrays):
        raise ValueError("content hash mismatch")
    meta = json.loads(meta_text)
    if meta.get("format") != FORMAT or meta.get("key") != key:
        raise ValueError("entry of another key or format")
    g = meta["geom"]
    geom = RouteGeometry(xy=arrays["geom_xy"], lane_ids=g["lane_ids"], lane_speed_mps=arrays["geom_lane_speed_mps"],
                         lane_width_m=arrays["geom_lane_width_m"], edge_ids=g["edge_ids"],
                         route_edges=tuple(g["route_edges"]), lanes_in_order=g["lanes_in_order"],
                         closed=g["closed"], laps=g["laps"], vclass=g["vclass"])
    path = ReferencePath(np.float64(arrays["ds_m"][()]), arrays["grid"], meta["closed"], meta["info"])
    return geom, path, arrays["lane_idx"]


def _copy(result: tuple) -> tuple:
    """A copy the caller may change without touching the memo (arrays and lists copied, not shared)."""
    import dataclasses

    geom, path, lane_idx = result
    geom = dataclasses.replace(geom, **{k: np.array(getattr(geom, k)) for k in _GEOM_ARRAYS},
                               **{k: list(getattr(geom, k)) for k in _GEOM_LISTS if k != "route_edges"})
    return geom, ReferencePath(path.ds_m, path.grid.copy(), path.closed, dict(path.info)), lane_idx.copy()


def _save(file: Path, payload: dict) -> None:
    import io

    file.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez(buf, **payload)
    atomic_write_bytes(file, buf.getvalue())  # a concurrent worker reads the old entry or the new one


def cached_route_path(entry, net_of, rspec, tol_m=None, ds_m: float = 0.25) -> tuple:
    """A route's geometry and reference path, from the memo, the disk cache or built (then stored).

    Parameters
    ----------
    entry : NetworkEntry
        The network.
    net_of : callable
        ``net_of()`` returns the sumolib network (called only when the path is built).
    rspec : RouteSpec
        The route.
    tol_m : float, optional
        A binding smoothing tolerance [m] (None: the entry's policy).
    ds_m : float
        Grid spacing [m].

    Returns
    -------
    (RouteGeometry, ReferencePath, numpy.ndarray)
        As :func:`.geometry.route_path` returns them (copies the caller may change).
    """
    from .geometry import route_path

    key = path_key(entry, rspec, tol_m, ds_m)
    if key in _MEMO:
        STATS["memo_hits"] += 1
        return _copy(_MEMO[key])
    d = cache_dir()
    file = None if d is None else d / f"{key[:32]}.npz"
    if file is not None and file.is_file():
        try:
            with np.load(file, allow_pickle=False) as data:
                result = _unpack(key, data)
            STATS["disk_hits"] += 1
            _MEMO[key] = result
            return _copy(result)
        except Exception:  # corrupt, truncated, another key: rebuilt below, never trusted
            STATS["rejected"] += 1
    result = route_path(entry, net_of(), rspec, tol_m, ds_m)
    STATS["built"] += 1
    if file is not None:
        try:
            _save(file, _pack(key, *result))
        except OSError:
            pass
    _MEMO[key] = _copy(result)
    return result


def clear_memo() -> None:
    """Forget this process's memo (tests)."""
    _MEMO.clear()


__all__ = ["cached_route_path", "path_key", "cache_dir", "clear_memo", "STATS", "FORMAT", "CODE_ROOTS"]
