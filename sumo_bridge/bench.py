"""``lateral-study bench``: what one co-simulated run costs, against SUMO's own step cost.

Six figures, each a median over repeats, measured side by side in one process:

1. the floor: SUMO alone stepping the paper track with the same traffic, the ego driven by SUMO;
2. our co-simulated run (``realistic``: 1 kHz control, plant RK4 at 0.1 ms, SUMO at 0.01 s), same
   traffic, through libsumo; its ratio to (1);
3. the same run through TraCI (socket, with subscriptions); its ratio to (2); beside it both backends
   without traffic, TraCI also without subscriptions;
4. a ``paper``-configuration run (10 microseconds, 100 000 control steps per simulated second) without
   traffic, as control steps per second and real-time factor;
5. the plant + controller kernel alone (no SUMO) in control steps per second, against the same kernel
   interpreted by Python (numba disabled, in a subprocess);
6. the cost per SUMO step against the traffic count, for (1) and (2).

``--sumo-lateral-resolution 0`` runs all of it with SUMO's sublane model off.

Compilation is excluded: every configuration is run once before it is timed.
"""

from __future__ import annotations

import functools
import json
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from .errors import UserError


def _median_time(fn, repeats: int) -> float:
    return statistics.median(fn() for _ in range(repeats))


def floor_run_s(sc, setup, counts: list | None = None) -> float:
    """SUMO alone on the set-up's network, route and traffic (:func:`sumo_bridge.sumo.backend.run_sumo_alone`)."""
    from .sumo.backend import run_sumo_alone

    return run_sumo_alone(sc, setup, counts)


@functools.cache
def _prepared(sc):
    """prepare(sc), once per scenario: a run reads its set-up and never writes it (0.5 s saved a run)."""
    from .runner import prepare

    return prepare(sc)


def cosim_run_s(sc, backend: str, subscriptions: bool | None = None) -> tuple[float, dict]:
    from .sim.loop import run_episode
    from .sumo.backend import SumoBackend

    setup = _prepared(sc)
    _rows, summ = run_episode(setup, SumoBackend(api_name=backend, subscriptions=subscriptions))
    return summ["wall_loop_s"], summ  # the stepping loop, as for the floor: SUMO start-up excluded


def kernel_steps_per_s(sc, n_periods: int) -> float:
    """Control steps per second of the compiled kernel alone (offline, no SUMO)."""
    from .runner import prepare
    from .sim.loop import NullBackend, run_episode

    setup = prepare(replace(sc, duration_s=n_periods * sc.resolved_dt_control_s))
    t0 = time.perf_counter()
    run_episode(setup, NullBackend())
    return n_periods / (time.perf_counter() - t0)


_PLAIN_SNIPPET = """
import json, sys, time
from dataclasses import replace
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.bench import kernel_steps_per_s
sc = Scenario(**json.loads(sys.argv[1]))
print(json.dumps(kernel_steps_per_s(sc, int(sys.argv[2]))))
"""


def plain_python_steps_per_s(sc_kwargs: dict, n_periods: int) -> float:
    """The same kernel interpreted by Python (NUMBA_DISABLE_JIT=1), in a fresh process."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    r = subprocess.run([sys.executable, "-c", _PLAIN_SNIPPET, json.dumps(sc_kwargs), str(n_periods)],
                       capture_output=True, text=True, env=env, timeout=600)
    if r.returncode != 0:
        raise UserError(f"plain-Python reference failed: {r.stderr.strip().splitlines()[-1:]}")
    return float(r.stdout.strip().splitlines()[-1])


def run_bench(quick: bool = False, repeats: int | None = None, traffic: int = 50, progress=print,
              lateral_resolution_m: float = 0.8) -> dict:
    from .sim.scenario import Scenario

    reps = repeats or (1 if quick else 3)
    dur = 5.0 if quick else 90.0
    levels = (0, 50) if quick else (0, 50, 200, 500)
    level_dur = 1.0 if quick else 1.5  # 150 SUMO steps: a stable per-step cost; 500 vehicles cost 14 ms a step
    base = Scenario(network="paper_track", controller="st-smc", config="realistic", duration_s=dur,
                    traffic=traffic, seed=0, sumo_lateral_resolution_m=lateral_resolution_m)
    res: dict = {"quick": quick, "repeats": reps, "duration_s": dur, "traffic": traffic,
                 "sumo_lateral_resolution_m": lateral_resolution_m,
                 "controller": base.controller, "cpu_count": os.cpu_count()}
    if lateral_resolution_m != 0.8:
        progress(f"SUMO sublane resolution {lateral_resolution_m:g} m" if lateral_resolution_m > 0
                 else "SUMO sublane model off")
    n_sumo = int(round(dur / base.sumo_step_s))

    progress("warming up (numba compile, SUMO start) ...")
    cosim_run_s(replace(base, duration_s=0.5), "libsumo")
    cosim_run_s(replace(base, config="paper", traffic=0, duration_s=0.05, controller="asmc-dob"), "libsumo")
    setup = _prepared(base)

    counts: list = []
    t1 = _median_time(lambda: floor_run_s(base, setup, counts), reps)
    mean_n = statistics.fmean(counts)
    res["1_floor_s"] = t1
    res["1_floor_us_per_step"] = t1 / n_sumo * 1e6
    res["1_mean_vehicles"] = mean_n
    progress(f"(1) SUMO alone, {traffic} vehicles, {dur:g} s:            {t1:8.3f} s  ({t1 / n_sumo * 1e6:.0f} us/step;"
             f" {mean_n:.1f} vehicles on average)")

    t2 = _median_time(lambda: cosim_run_s(base, "libsumo")[0], reps)
    res["2_cosim_libsumo_s"] = t2
    res["2_over_1"] = t2 / t1
    progress(f"(2) co-simulated, realistic, libsumo:           {t2:8.3f} s  ratio (2)/(1) = {t2 / t1:.2f}")

    r3 = max(1, reps - 1)
    t3 = _median_time(lambda: cosim_run_s(base, "traci")[0], r3)
    res["3_cosim_traci_s"] = t3
    res["3_over_2"] = t3 / t2
    progress(f"(3) co-simulated, realistic, TraCI:             {t3:8.3f} s  ratio (3)/(2) = {t3 / t2:.2f}")
    # where the time goes, per SUMO step: our work on top of SUMO's (2)-(1), TraCI's socket cost (3)-(2)
    ours = (t2 - t1) / n_sumo * 1e6
    sock = (t3 - t2) / n_sumo * 1e6
    # our loop alone: the same configuration offline (kernel + Python loop, no SUMO)
    per_sumo = round(base.sumo_step_s / base.resolved_dt_control_s)
    kern = statistics.median(per_sumo / kernel_steps_per_s(base, 2_000 if quick else 20_000) * 1e6
                             for _ in range(reps))
    res["3_per_step_us"] = {"sumo": t1 / n_sumo * 1e6, "ours_over_sumo": ours, "loop_without_sumo": kern,
                            "traci_over_libsumo": sock}
    progress(f"    per SUMO step: SUMO alone {t1 / n_sumo * 1e6:.0f} us; (2)-(1) {ours:.0f} us; our loop without SUMO "
             f"{kern:.0f} us; (3)-(2), TraCI's cost, {sock:.0f} us")

    # without traffic SUMO's stepping does not dominate either run: the ratio shows TraCI's own cost,
    # with subscriptions and as a client without them pays it (one socket round trip per read)
    empty = replace(base, traffic=0)
    t2e = _median_time(lambda: cosim_run_s(empty, "libsumo")[0], r3)
    t3e = _median_time(lambda: cosim_run_s(empty, "traci")[0], 1)
    t3p = _median_time(lambda: cosim_run_s(empty, "traci", subscriptions=False)[0], 1)
    res["3_no_traffic_libsumo_s"] = t2e
    res["3_no_traffic_traci_s"] = t3e
    res["3_no_traffic_ratio"] = t3e / t2e
    res["3_no_traffic_traci_plain_calls_s"] = t3p
    res["3_no_traffic_plain_calls_ratio"] = t3p / t2e
    progress(f"(3) without traffic: libsumo {t2e:.3f} s, TraCI {t3e:.3f} s (ratio {t3e / t2e:.2f}), TraCI without "
             f"subscriptions {t3p:.3f} s (ratio {t3p / t2e:.2f})")

    paper = replace(base, config="paper", traffic=0, controller="asmc-dob")
    t4 = _median_time(lambda: cosim_run_s(paper, "libsumo")[0], reps)
    n4 = dur / paper.resolved_dt_control_s
    res["4_paper_s"] = t4
    res["4_paper_steps_per_s"] = n4 / t4
    res["4_paper_realtime_factor"] = dur / t4
    progress(f"(4) paper config (10 us), asmc-dob, no traffic: {t4:8.3f} s  {n4 / t4 / 1e6:.2f} M steps/s, "
             f"{dur / t4:.1f}x real time")

    n5 = 200_000 if quick else 1_000_000
    k5 = statistics.median(kernel_steps_per_s(paper, n5) for _ in range(reps))
    n_plain = 3_000 if quick else 20_000
    p5 = plain_python_steps_per_s({"network": "paper_track", "controller": "asmc-dob", "config": "paper",
                                   "traffic": 0}, n_plain)
    res["5_kernel_steps_per_s"] = k5
    res["5_plain_python_steps_per_s"] = p5
    res["5_speedup"] = k5 / p5
    progress(f"(5) plant+controller alone: compiled {k5 / 1e6:.2f} M steps/s, plain Python {p5 / 1e3:.1f} k steps/s,"
             f" {k5 / p5:.0f}x")

    res["6_levels"] = []
    for n in levels:
        sc = replace(base, traffic=n, duration_s=level_dur)
        ns = int(round(level_dur / sc.sumo_step_s))
        st = _prepared(sc)
        f = statistics.median(floor_run_s(sc, st) for _ in range(max(1, reps - 1)))
        c = statistics.median(cosim_run_s(sc, "libsumo")[0] for _ in range(max(1, reps - 1)))
        row = {"traffic": n, "floor_us_per_step": f / ns * 1e6, "cosim_us_per_step": c / ns * 1e6,
               "ratio": c / f}
        res["6_levels"].append(row)
        progress(f"(6) traffic {n:4d}: SUMO alone {row['floor_us_per_step']:7.0f} us/step, co-simulated "
                 f"{row['cosim_us_per_step']:7.0f} us/step, ratio {row['ratio']:.2f}")
    return res


def main_bench(a) -> int:
    t0 = time.perf_counter()
    res = run_bench(quick=a.quick, repeats=a.repeats, traffic=a.traffic,
                    lateral_resolution_m=a.sumo_lateral_resolution_m)
    res["bench_wall_s"] = time.perf_counter() - t0
    print(f"bench wall time {res['bench_wall_s']:.1f} s")
    if a.json:
        from .sim.results import write_json

        write_json(Path(a.json), res)
        print(f"wrote {a.json}")
    return 0


__all__ = ["run_bench", "main_bench", "math"]
