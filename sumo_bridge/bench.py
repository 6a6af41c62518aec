"""``lateral-study bench``: where users wait, measured side by side in one run, against goals.

Every figure is a median over repeats (``--repeats``, default 3; ``--quick`` 1), SUMO start-up excluded
from the per-step figures:

1. the floor: SUMO alone stepping the paper track for 90 s with 50 vehicles, the ego driven by SUMO;
2. our co-simulated run (``realistic``: 1 kHz control, plant RK4 at 0.25 ms, SUMO at 0.01 s), same traffic,
   through libsumo. Goal: (2)/(1) <= 1.5;
3. the same run through TraCI (a socket, per-step reads subscribed): its per-step cost and its ratio to
   (2), reported with no goal (with traffic, SUMO's own step dominates both backends);
4. the paper-literal run: ``paper`` configuration (10 us: 9 M plant and controller steps in 90 s),
   asmc-dob, no traffic. Goal: <= 4 s;
5. the plant + controller kernel alone against the same code interpreted by Python (numba disabled, in a
   subprocess). Goal: >= 20x;
6. start-up: the whole process ``lateral-study run --duration 1 --traffic 0 --no-plot --quiet`` against a
   bare script that imports libsumo, starts SUMO on the same network and steps it 100 times.
   Goal: <= 3x;
7. batch: ``lateral-study batch`` of 40 runs of 10 s with 5 vehicles on 2 workers (the whole command).
   Goal: wall <= 1.3 x (sum of the runs' own loop times ``wall_loop_s``) / 2 + 2 s (starting the workers);
8. the co-simulated per-SUMO-step cost of the 90 s realistic run without traffic, and of our loop alone
   (the same run offline). Goal: <= 50 us;
9. the cold-cache compile: ``lateral-study warmup`` in a fresh process with an empty cache folder
   (reported, no goal; skipped with ``--quick``);
10. the per-step cost against the traffic count, for (1) and (2);
11. - 13. where a study's user waits: the offline realistic run, tuning throughput and the fair comparison
    from scratch, today's way against the old (:mod:`sumo_bridge.bench_studies`);
14. the Magic Formula tyre in the kernel: control periods per second of the realistic configuration offline
    (two tyre forces per RK4 stage) with ``--tyre pacejka`` against Dugoff, measured
    alternately. Goal: >= 2/3 of Dugoff's speed (the same speed class);
15. the MPC: a 90 s realistic run offline on the paper track, its loop's wall time and the planner's
    solves, median and 99th-percentile solve time (no goal).

``--sumo-lateral-resolution 0`` runs (1)-(3), (8) and (10) with SUMO's sublane model off. The bench
prints the machine's load average before and after: the project's machine is shared, and figures move
by 10-20 % between runs.
"""

from __future__ import annotations

import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from .errors import UserError

if TYPE_CHECKING:
    from .sim.results import RunSummary

GOALS = {  # name: (operator, bound, what)
    "coupling_ratio": ("<=", 1.5, "(2)/(1) co-simulated / SUMO alone, 50 vehicles"),
    "paper_run_s": ("<=", 4.0, "(4) paper-literal 90 s run [s]"),
    "kernel_speedup": (">=", 20.0, "(5) kernel / plain Python"),
    "startup_ratio": ("<=", 3.0, "(6) start-up / bare libsumo script"),
    "batch_margin": ("<=", 1.0, "(7) batch wall / (1.3 sum(wall_loop_s)/2 + 2 s)"),
    "no_traffic_step_us": ("<=", 50.0, "(8) co-simulated step without traffic [us]"),
    "pacejka_speed": (">=", 2.0 / 3.0, "(14) kernel with the Pacejka tyre / with Dugoff"),
}


def _median(fn, repeats: int) -> float:
    return statistics.median(fn() for _ in range(repeats))


def floor_run_s(sc, setup, counts: list | None = None) -> float:
    """SUMO alone on the set-up's network, route and traffic (:func:`sumo_bridge.sumo.backend.run_sumo_alone`)."""
    from .sumo.backend import run_sumo_alone

    return run_sumo_alone(sc, setup, counts)


@functools.cache
def _prepared(sc):
    """prepare(sc), once per scenario: a run reads its set-up and never writes it."""
    from .runner import prepare

    return prepare(sc)


def cosim_run_s(sc, backend: str, subscriptions: bool | None = None) -> tuple[float, "RunSummary"]:
    """Wall time of the stepping loop of one co-simulated run (SUMO start-up excluded) and its summary."""
    from .sim.loop import run_episode
    from .sumo.backend import SumoBackend

    _rows, summ = run_episode(_prepared(sc), SumoBackend(api_name=backend, subscriptions=subscriptions))
    return summ.wall_loop_s, summ


def offline_run_s(sc) -> float:
    """Wall time of the loop of the same run without SUMO (kernel + Python loop)."""
    from .sim.loop import NullBackend, run_episode

    return run_episode(_prepared(sc), NullBackend())[1].wall_loop_s


class _CallTimer:
    """Wraps the SUMO API module (and its ``vehicle``/``simulation`` domains): each call's wall time is
    added to ``sink[name]``."""

    def __init__(self, target, sink: dict, prefix: str = ""):
        self._target, self._sink, self._prefix = target, sink, prefix

    def __getattr__(self, name):
        attr = getattr(self._target, name)
        if name in ("vehicle", "simulation"):
            return _CallTimer(attr, self._sink, name + ".")
        if not callable(attr):
            return attr
        key, sink = self._prefix + name, self._sink

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return attr(*a, **k)
            finally:
                sink[key] = sink.get(key, 0.0) + time.perf_counter() - t0

        return timed


def sumo_call_costs(sc) -> dict:
    """Wall time per SUMO step of each libsumo call the backend makes in the stepping loop [us] (one run;
    the proxy adds ~0.3 us per call, so the parts sum to a little more than the plain run)."""
    from .sim.loop import run_episode
    from .sumo.backend import SumoBackend

    sink: dict = {}

    class Timed(SumoBackend):
        def start(self, setup, pose0):
            super().start(setup, pose0)
            self.api = _CallTimer(self.api, sink)

    _rows, summ = run_episode(_prepared(sc), Timed())
    n = int(round(sc.duration_s / sc.sumo_step_s))
    return {k: v / n * 1e6 for k, v in sorted(sink.items(), key=lambda kv: -kv[1])}


def kernel_steps_per_s(sc, n_periods: int) -> float:
    """Control steps per second of the compiled kernel alone (offline, no SUMO)."""
    from .runner import prepare
    from .sim.loop import NullBackend, run_episode

    setup = prepare(replace(sc, duration_s=n_periods * sc.resolved_dt_control_s))
    return n_periods / run_episode(setup, NullBackend())[1].wall_loop_s


_PLAIN_SNIPPET = """
import json, sys
from sumo_bridge.sim.scenario import Scenario
from sumo_bridge.bench import kernel_steps_per_s
sc = Scenario(**json.loads(sys.argv[1]))
print(json.dumps(kernel_steps_per_s(sc, int(sys.argv[2]))))
"""


def _subprocess_env(**extra) -> dict:
    env = dict(os.environ, **extra)
    root = str(Path(__file__).resolve().parent.parent)  # this checkout, whatever the caller's path
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def plain_python_steps_per_s(sc_kwargs: dict, n_periods: int) -> float:
    """The same kernel interpreted by Python (NUMBA_DISABLE_JIT=1), in a fresh process."""
    r = subprocess.run([sys.executable, "-c", _PLAIN_SNIPPET, json.dumps(sc_kwargs), str(n_periods)],
                       capture_output=True, text=True, env=_subprocess_env(NUMBA_DISABLE_JIT="1"), timeout=600)
    if r.returncode != 0:
        raise UserError(f"plain-Python reference failed: {r.stderr.strip().splitlines()[-1:]}")
    return float(r.stdout.strip().splitlines()[-1])


_BARE_SNIPPET = """
import json, sys
import libsumo
libsumo.start(json.loads(sys.argv[1]))
for _ in range(100):
    libsumo.simulationStep()
libsumo.close()
"""


def _timed_process(cmd: list[str], cwd: Path, env: dict | None = None, timeout: float = 900.0) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env or _subprocess_env(),
                       timeout=timeout)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise UserError(f"bench: {' '.join(cmd[:4])} ... failed: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
    return dt


def startup_s(work: Path, net_file: Path, repeats: int, lateral_resolution_m: float) -> tuple[float, float]:
    """(whole-process ``run --duration 1 --traffic 0 --no-plot --quiet`` [s], bare libsumo script [s]),
    medians over interleaved repeats (after one untimed run of each, so both find warm OS caches)."""
    from .sumo.session import sumo_command

    bare = [sys.executable, "-c", _BARE_SNIPPET,
            json.dumps(sumo_command(net_file, 0.01, 0, lateral_resolution_m=lateral_resolution_m))]
    run = [sys.executable, "-m", "sumo_bridge.cli", "run", "--duration", "1", "--traffic", "0", "--no-plot",
           "--quiet", "--overwrite", "--out", str(work / "startup_run"),
           "--sumo-lateral-resolution", repr(float(lateral_resolution_m))]
    _timed_process(bare, work)
    _timed_process(run, work)
    t_bare, t_run = [], []
    for _ in range(repeats):
        t_bare.append(_timed_process(bare, work))
        t_run.append(_timed_process(run, work))
    return statistics.median(t_run), statistics.median(t_bare)


def batch_figures(work: Path, n_runs: int, duration_s: float, traffic: int, workers: int = 2) -> dict:
    """``lateral-study batch`` of ``n_runs`` seeds on the paper track, timed as a whole command; the sum
    of the runs' own loop times from their records."""
    spec = work / "bench_batch.toml"
    spec.write_text(
        '[study]\nname = "bench_batch"\n\n[scenario]\nnetwork = "paper_track"\ncontroller = "st-smc"\n'
        f'config = "realistic"\nduration_s = {float(duration_s)!r}\ntraffic = {int(traffic)}\n\n'
        f"[sweep]\nseed = {list(range(n_runs))}\n")
    out = work / "bench_batch"
    wall = _timed_process([sys.executable, "-m", "sumo_bridge.cli", "batch", str(spec), "--out", str(out),
                           "--workers", str(workers), "--quiet"], work)
    recs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    ok = [r for r in recs if r.get("status") == "ok"]
    if len(ok) != n_runs:
        raise UserError(f"bench: batch recorded {len(ok)} of {n_runs} runs")
    loop = sum(r["summary"]["wall_loop_s"] for r in ok)
    bound = 1.3 * loop / workers + 2.0
    return {"runs": n_runs, "duration_s": duration_s, "traffic": traffic, "workers": workers, "wall_s": wall,
            "sum_wall_loop_s": loop, "bound_s": bound, "margin": wall / bound}


def cold_compile_s(work: Path) -> dict:
    """``lateral-study warmup`` in a fresh process with an empty cache folder: the whole command [s] and
    its kernel stage [s] (parsed from its output)."""
    cache = work / "cold_cache"
    env = _subprocess_env(LATERAL_STUDY_CACHE_DIR=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "sumo_bridge.cli", "warmup"], cwd=work, capture_output=True,
                       text=True, env=env, timeout=1800)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise UserError(f"bench: cold warm-up failed: {(r.stderr.strip().splitlines() or ['?'])[-1]}")
    kernel = float("nan")
    for line in r.stdout.splitlines():
        if "simulation kernel" in line and " in " in line:
            kernel = float(line.rsplit(" in ", 1)[1].split()[0])
    return {"warmup_s": wall, "kernel_s": kernel}


def _check(name: str, value: float) -> dict:
    op, bound, what = GOALS[name]
    met = value <= bound if op == "<=" else value >= bound
    return {"goal": name, "what": what, "value": value, "op": op, "bound": bound, "met": bool(met)}


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return []


@dataclass
class _Bench:
    """One bench: its scenarios, repeats, the figures so far (``res``) and the goals checked."""

    quick: bool
    reps: int
    traffic: int
    lateral_resolution_m: float
    progress: Callable[[str], None]
    res: dict = field(default_factory=dict)
    goals: list = field(default_factory=list)
    setup: object = None  # the RunSetup of ``base`` (after the warm-up)

    def __post_init__(self) -> None:
        from .sim.scenario import Scenario

        self.r2 = max(1, self.reps - 1)
        self.dur = 5.0 if self.quick else 90.0
        self.base = Scenario(network="paper_track", controller="st-smc", config="realistic", duration_s=self.dur,
                             traffic=self.traffic, seed=0, sumo_lateral_resolution_m=self.lateral_resolution_m)
        self.paper = replace(self.base, config="paper", traffic=0, controller="asmc-dob")
        self.empty = replace(self.base, traffic=0)
        self.n_sumo = int(round(self.dur / self.base.sumo_step_s))

    def us_per_step(self, t_s: float) -> float:
        """A run's wall time as microseconds per SUMO step of the bench's duration."""
        return t_s / self.n_sumo * 1e6

    def goal(self, name: str, value: float) -> None:
        self.goals.append(_check(name, value))


def _start(b: _Bench) -> None:
    b.res.update(quick=b.quick, repeats=b.reps, duration_s=b.dur, traffic=b.traffic,
                 sumo_lateral_resolution_m=b.lateral_resolution_m, controller=b.base.controller,
                 cpu_count=os.cpu_count(), load_average_before=_load())
    b.progress(f"lateral-study bench: medians of {b.reps} repeat(s); {os.cpu_count()} CPUs, load average "
               f"{' '.join(map(str, b.res['load_average_before']))} (1, 5, 15 min)")
    if b.lateral_resolution_m != 0.8:
        b.progress(f"SUMO sublane resolution {b.lateral_resolution_m:g} m" if b.lateral_resolution_m > 0
                   else "SUMO sublane model off")
    b.progress("warming up (compiled code from the cache, SUMO start) ...")
    cosim_run_s(replace(b.base, duration_s=0.5), "libsumo")
    cosim_run_s(replace(b.paper, duration_s=0.05), "libsumo")
    b.setup = _prepared(b.base)


def _coupling(b: _Bench) -> None:
    """(1) SUMO alone, (2) co-simulated through libsumo, (3) through TraCI."""
    res, dur, traffic = b.res, b.dur, b.traffic
    counts: list = []
    t1 = _median(lambda: floor_run_s(b.base, b.setup, counts), b.reps)
    res.update({"1_floor_s": t1, "1_floor_us_per_step": b.us_per_step(t1), "1_mean_vehicles": statistics.fmean(counts)})
    b.progress(f"(1) SUMO alone, {traffic} vehicles, {dur:g} s:              {t1:8.3f} s  "
               f"({b.us_per_step(t1):.0f} us/step; {res['1_mean_vehicles']:.1f} vehicles on average)")
    t2 = _median(lambda: cosim_run_s(b.base, "libsumo")[0], b.reps)
    res.update({"2_cosim_libsumo_s": t2, "2_over_1": t2 / t1})
    b.goal("coupling_ratio", t2 / t1)
    b.progress(f"(2) co-simulated, realistic, libsumo:             {t2:8.3f} s  ({b.us_per_step(t2):.0f} us/step)  "
               f"(2)/(1) = {t2 / t1:.2f}")
    t3 = _median(lambda: cosim_run_s(b.base, "traci")[0], b.r2)
    res.update({"3_cosim_traci_s": t3, "3_over_2": t3 / t2, "3_traci_us_per_step": b.us_per_step(t3),
                "3_traci_extra_us_per_step": b.us_per_step(t3 - t2)})
    b.progress(f"(3) co-simulated, realistic, TraCI:               {t3:8.3f} s  ({b.us_per_step(t3):.0f} us/step, "
               f"{b.us_per_step(t3 - t2):.0f} us more than libsumo)  TraCI/libsumo = {t3 / t2:.2f}  [no goal]")


def _kernel(b: _Bench) -> None:
    """(4) the paper-literal run, (5) the kernel against plain Python."""
    res, dur, paper = b.res, b.dur, b.paper
    t4 = _median(lambda: cosim_run_s(paper, "libsumo")[0], b.reps)
    n4 = dur / paper.resolved_dt_control_s
    res.update({"4_paper_s": t4, "4_paper_steps_per_s": n4 / t4, "4_paper_realtime_factor": dur / t4})
    if not b.quick:
        b.goal("paper_run_s", t4)
    b.progress(f"(4) paper config (10 us), asmc-dob, no traffic:   {t4:8.3f} s  ({n4 / 1e6:.1f} M steps, "
               f"{n4 / t4 / 1e6:.2f} M steps/s, {dur / t4:.1f}x real time)")
    n5 = 200_000 if b.quick else 1_000_000
    k5 = _median(lambda: kernel_steps_per_s(paper, n5), b.reps)
    p5 = plain_python_steps_per_s({"network": "paper_track", "controller": "asmc-dob", "config": "paper",
                                   "traffic": 0}, 3_000 if b.quick else 20_000)
    res.update({"5_kernel_steps_per_s": k5, "5_plain_python_steps_per_s": p5, "5_speedup": k5 / p5})
    b.goal("kernel_speedup", k5 / p5)
    b.progress(f"(5) plant+controller alone: compiled {k5 / 1e6:.2f} M steps/s, plain Python {p5 / 1e3:.1f} k "
               f"steps/s: {k5 / p5:.0f}x")


def _processes(b: _Bench, work: Path) -> None:
    """(6) start-up and (7) a batch, as whole commands."""
    t_run, t_bare = startup_s(work, b.setup.net_file, b.reps, b.lateral_resolution_m)
    b.res.update({"6_startup_run_s": t_run, "6_startup_bare_s": t_bare, "6_startup_ratio": t_run / t_bare})
    b.goal("startup_ratio", t_run / t_bare)
    b.progress(f"(6) start-up: `run --duration 1 --traffic 0 --no-plot --quiet` {t_run:.2f} s; bare libsumo "
               f"script (start, 100 steps) {t_bare:.2f} s: {t_run / t_bare:.2f}x")
    bt = batch_figures(work, 6 if b.quick else 40, 2.0 if b.quick else 10.0, 5)
    b.res["7_batch"] = bt
    if not b.quick:
        b.goal("batch_margin", bt["margin"])
    b.progress(f"(7) batch: {bt['runs']} runs of {bt['duration_s']:g} s, traffic {bt['traffic']}, {bt['workers']} "
               f"workers: {bt['wall_s']:.1f} s; sum of wall_loop_s {bt['sum_wall_loop_s']:.1f} s, bound "
               f"1.3 x {bt['sum_wall_loop_s']:.1f}/{bt['workers']} + 2 = {bt['bound_s']:.1f} s "
               f"(wall/bound {bt['margin']:.2f})")


def _no_traffic(b: _Bench, work: Path) -> None:
    """(8) the step without traffic and SUMO's calls in it, (9) the cold-cache compile."""
    t8 = _median(lambda: cosim_run_s(b.empty, "libsumo")[0], b.reps)
    t8_off = _median(lambda: offline_run_s(b.empty), b.reps)
    b.res.update({"8_no_traffic_us_per_step": b.us_per_step(t8), "8_offline_us_per_step": b.us_per_step(t8_off),
                  "8_sumo_side_us_per_step": b.us_per_step(t8 - t8_off)})
    b.goal("no_traffic_step_us", b.res["8_no_traffic_us_per_step"])
    b.progress(f"(8) no traffic, {b.dur:g} s: co-simulated {b.us_per_step(t8):.0f} us/step = our loop "
               f"{b.us_per_step(t8_off):.0f} us (offline) + SUMO's side {b.us_per_step(t8 - t8_off):.0f} us")
    calls = sumo_call_costs(b.empty)
    b.res["8_sumo_calls_us_per_step"] = calls
    top = [(k, v) for k, v in calls.items() if v >= 0.5]
    rest = sum(v for k, v in calls.items() if v < 0.5)
    b.progress("    SUMO's side per step: " + ", ".join(f"{k} {v:.1f} us" for k, v in top)
               + f", {len(calls) - len(top)} other calls {rest:.1f} us")
    if b.quick:
        b.progress("(9) cold-cache compile: skipped with --quick")
        return
    c = cold_compile_s(work)
    b.res["9_cold"] = c
    b.progress(f"(9) cold-cache compile: `lateral-study warmup` with an empty cache {c['warmup_s']:.1f} s "
               f"(the kernel for every law, with the helpers it calls: {c['kernel_s']:.1f} s)  [no goal]")


def _levels(b: _Bench) -> None:
    """(10) the per-step cost of (1) and (2) against the traffic count."""
    levels = (0, 50) if b.quick else (0, 50, 200, 500)
    level_dur = 1.0 if b.quick else 1.5  # 150 SUMO steps: a stable per-step cost; 500 vehicles cost 14 ms a step
    b.res["10_levels"] = []
    for n in levels:
        sc = replace(b.base, traffic=n, duration_s=level_dur)
        ns = int(round(level_dur / sc.sumo_step_s))
        st = _prepared(sc)
        f = _median(lambda: floor_run_s(sc, st), b.r2)
        c = _median(lambda: cosim_run_s(sc, "libsumo")[0], b.r2)
        row = {"traffic": n, "floor_us_per_step": f / ns * 1e6, "cosim_us_per_step": c / ns * 1e6, "ratio": c / f}
        b.res["10_levels"].append(row)
        b.progress(f"(10) traffic {n:4d}: SUMO alone {row['floor_us_per_step']:7.0f} us/step, co-simulated "
                   f"{row['cosim_us_per_step']:7.0f} us/step, ratio {row['ratio']:.2f}")


def _models(b: _Bench) -> None:
    """(14) the Pacejka tyre against Dugoff in the kernel, (15) the MPC's solves."""
    n = 20_000 if b.quick else 100_000
    speeds: dict = {"dugoff": [], "pacejka": []}
    for _ in range(b.reps):  # alternately, so that a change of the machine's load hits both alike
        for tyre in speeds:
            speeds[tyre].append(kernel_steps_per_s(replace(b.empty, tyre=tyre), n))
    kd, kp = statistics.median(speeds["dugoff"]), statistics.median(speeds["pacejka"])
    b.res.update({"14_dugoff_steps_per_s": kd, "14_pacejka_steps_per_s": kp, "14_pacejka_over_dugoff": kp / kd})
    b.goal("pacejka_speed", kp / kd)
    b.progress(f"(14) kernel, realistic, offline: Dugoff {kd / 1e3:.0f} k, Pacejka {kp / 1e3:.0f} k control "
               f"periods/s: {kp / kd:.2f}")
    from .runner import prepare
    from .sim.loop import NullBackend, run_episode

    setup = prepare(replace(b.empty, controller="mpc"))
    s = run_episode(setup, NullBackend())[1]
    b.res.update({"15_mpc_wall_loop_s": s.wall_loop_s, "15_mpc_solves": s.mpc_solves,
                  "15_mpc_failures": s.mpc_failures, "15_mpc_solve_median_s": s.mpc_solve_median_s,
                  "15_mpc_solve_p99_s": s.mpc_solve_p99_s})
    b.progress(f"(15) mpc, {b.dur:g} s offline: {s.wall_loop_s:.2f} s; {s.mpc_solves} solves, "
               f"{s.mpc_failures} failed, per solve median {s.mpc_solve_median_s * 1e3:.2f} ms, "
               f"p99 {s.mpc_solve_p99_s * 1e3:.2f} ms  [no goal]")


def run_bench(quick: bool = False, repeats: int | None = None, traffic: int = 50, progress=print,
              lateral_resolution_m: float = 0.8) -> dict:
    """Measure every figure of the module docstring; returns them (with ``goals``, each met or not) and
    prints each line through ``progress`` as it is measured."""
    b = _Bench(quick, repeats or (1 if quick else 3), traffic, lateral_resolution_m, progress)
    _start(b)
    _coupling(b)
    _kernel(b)
    with tempfile.TemporaryDirectory(prefix="lateral-bench-") as tmp:
        _processes(b, Path(tmp))
        _no_traffic(b, Path(tmp))
    _levels(b)
    with tempfile.TemporaryDirectory(prefix="lateral-bench-") as tmp:
        from .bench_studies import study_figures

        study_figures(b, Path(tmp), _subprocess_env)
    _models(b)
    res = b.res
    res["goals"] = b.goals
    res["load_average_after"] = _load()
    progress("goals:")
    for g in b.goals:
        progress(f"  {'met    ' if g['met'] else 'NOT MET'}  {g['what']}: {g['value']:.3g} {g['op']} {g['bound']:g}")
    if quick:
        progress("  (--quick: (4) is a 5 s run, so its 90 s goal is not checked; (7) is a 6-run batch; (11)-(13) "
                 "are short runs and a short tune, their goals not checked)")
    progress(f"load average after: {' '.join(map(str, res['load_average_after']))}")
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


__all__ = ["run_bench", "main_bench", "GOALS"]
