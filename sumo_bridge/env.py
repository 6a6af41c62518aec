"""The step API: your own controller, in Python, in the same co-simulation.

``Env`` runs a scenario exactly as ``lateral-study run`` does (the road, the speed profile, the plant, the
actuator, SUMO and its traffic, the coupling check, the statistics at the control rate) with the steering
command coming from Python instead of a compiled law::

    env = Env(duration_s=20.0, traffic=0, e_y0_m=0.3)
    obs = env.reset()
    while not env.done:
        obs = env.step(-0.5 * obs.e_y_m - 1.0 * obs.e_psi_rad)   # road-wheel angle command [rad]
    res = env.close()    # the RunResult: summary, time series, the run folder with out=...

or, with a callback, ``Env(...).run(lambda obs: ...)``. The controller is asked every ``action_period_s``
(default: the configuration's control period, 1 ms in ``realistic``) and its command is held until the
next (a zero-order hold), then limited and delayed by the actuator as any law's. Observations are
:class:`Observation` objects whose fields are named as the time-series columns (``e_y_m``, ``e_psi_rad``,
``kappa_1pm``, ``vx_mps``, ...), measured as a compiled law would see them (sensor noise and delay
included). Results are written in the run schema (``timeseries.csv``, ``summary.json``,
``scenario.json``), so ``table``, ``compare``, ``map`` and ``animate`` read them like any run.

Inside the loop (``sumo_bridge.sim.loop``) the controller is a *stage* (``sumo_bridge.sim.stage``): the one
co-simulation loop stops the compiled kernel at the stage's period, hands it the observation, and the law
``controllers.external`` returns the command it wrote. ``docs/step_api.md`` documents this with a runnable
example; ``sumo_bridge.gymenv`` offers it as a Gymnasium environment.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from controllers import external
from controllers.base import Nom, Obs

from .errors import UserError

OBS_FIELDS: tuple[str, ...] = (
    "t_s", "s_m", "e_y_m", "e_psi_rad", "y_l_m", "kappa_1pm", "dkappa_ds_1pm2", "vx_mps", "ax_mps2", "vy_mps",
    "r_radps", "delta_rad", "s_dot_mps", "v_ref_mps", "v_cap_mps", "leader_gap_m", "ttc_s",
)
"""The fields of an :class:`Observation`, in the order of :meth:`Observation.to_array` (the Gymnasium
observation vector)."""


@dataclass(frozen=True, slots=True)
class Observation:
    """What the controller sees at the start of a control period, named as the time-series columns (SI).

    Measured (as a compiled law sees them, with the scenario's sensor noise and measurement delay): ``t_s``,
    ``s_m`` arc length, ``e_y_m`` lateral error of the CG (left of the path > 0), ``e_psi_rad`` heading
    error, ``kappa_1pm`` path curvature (left turn > 0), ``dkappa_ds_1pm2``, ``vx_mps``, ``ax_mps2``,
    ``vy_mps``, ``r_radps`` yaw rate, ``delta_rad`` the actual road-wheel angle, ``s_dot_mps``. Derived:
    ``y_l_m`` = e_y + L_s sin(e_psi) (the look-ahead error, L_s the scenario's ``lookahead_m``),
    ``v_ref_mps`` the speed profile at s. From SUMO's last step: ``v_cap_mps`` SUMO's follow speed behind
    the leader (inf: no constraint), ``leader_gap_m`` the bumper-to-bumper gap and ``ttc_s`` the time to
    collision with it (NaN: none). ``preview_x_m, preview_y_m``: the path point ``preview`` ahead, in the
    vehicle frame (NaN unless the Env was asked for it)."""

    t_s: float
    s_m: float
    e_y_m: float
    e_psi_rad: float
    y_l_m: float
    kappa_1pm: float
    dkappa_ds_1pm2: float
    vx_mps: float
    ax_mps2: float
    vy_mps: float
    r_radps: float
    delta_rad: float
    s_dot_mps: float
    v_ref_mps: float
    v_cap_mps: float
    leader_gap_m: float
    ttc_s: float
    preview_x_m: float = math.nan
    preview_y_m: float = math.nan

    def to_array(self) -> np.ndarray:
        """The fields of :data:`OBS_FIELDS` as a float64 vector."""
        return np.array([getattr(self, f) for f in OBS_FIELDS], dtype=np.float64)


class Env:
    """One scenario with a Python controller; see the module docstring.

    ``scenario`` and ``**overrides`` as for :func:`sumo_bridge.run` (a Scenario, a mapping, a TOML path or
    a shipped example's name; keyword overrides by field name); the scenario's ``controller`` is not used.
    ``name``: the controller's label in the results (``scenario.json``'s ``controller`` is
    ``python:<name>``). ``action_period_s``: how often the controller is asked [s] (a multiple of the
    control period; default the control period). ``out``: write the run folder there when the run ends
    (a non-empty folder needs ``overwrite``). ``backend``: ``libsumo`` (default), ``traci`` or ``none``
    (offline). ``preview``: (base [m], time [s]) of a path preview point in the observation (l_d = base
    + time v_x), as pure pursuit uses. ``record_neighbours_m``: record the vehicles within this radius for
    ``lateral-study animate``."""

    def __init__(self, scenario=None, *, name: str = "python", action_period_s: float | None = None,
                 out: str | Path | None = None, overwrite: bool = False, backend: str = "libsumo",
                 preview: tuple[float, float] | None = None, record_neighbours_m: float | None = None,
                 plot: bool = True, **overrides):
        from .api import make_scenario

        self.scenario = make_scenario(scenario, **overrides)
        self.name = str(name)
        self.backend_name = backend
        self.out = Path(out) if out is not None else None
        self.overwrite = overwrite
        self.plot = plot
        self.preview = preview
        self.record_neighbours_m = record_neighbours_m
        dt = self.scenario.resolved_dt_control_s
        self.dt_control_s = dt
        period = dt if action_period_s is None else float(action_period_s)
        n = int(round(period / dt))
        if not (n >= 1 and abs(n * dt - period) <= 1e-9 * max(1.0, period)):
            raise UserError(f"action_period_s must be a multiple of the control period {dt:g} s, got {period:g}")
        self.action_period_s = n * dt
        self._period = n
        self._gen = None
        self._point = None
        self.setup = None
        self.result = None
        self.done = False

    # ----------------------------------------------------------------------------------------- set-up
    @property
    def vehicle(self):
        """The nominal vehicle (``vehiclemodel.params.VehicleParams``: lf_m, lr_m, mass_kg, ...) the
        controller may assume (the plant may differ: ``uncertainty``)."""
        return self._setup().vehicle

    @property
    def delta_max_rad(self) -> float:
        """The steering limit [rad] (commands beyond it are clipped, and counted as saturated)."""
        return float(self._setup().nom[Nom.DELTA_MAX_RAD])

    def _setup(self):
        if self.setup is None:
            from .runner import prepare

            setup = prepare(self.scenario)
            nom = setup.nom.copy()
            nom[Nom.PREVIEW_BASE_M], nom[Nom.PREVIEW_TIME_S] = self.preview or (0.0, 0.0)
            gains = external.ExternalGains()
            # the scenario's own law is not run: its gains and its stability warnings do not apply
            self.setup = dataclasses.replace(setup, spec=external.SPEC, gains=gains, gains_arr=np.zeros(0),
                                             nom=nom, warnings=tuple(setup.road.warnings))
        return self.setup

    def reset(self) -> Observation:
        """Start the run (SUMO, the traffic, the ego at its start); returns the first observation. A run
        still going is ended first (its results are discarded)."""
        from .runner import backend_for, run_backend
        from .sim.loop import episode

        self._discard()
        setup = self._setup()
        if self.out is not None:
            from .package_data import check_out_dir

            self.out = check_out_dir(self.out, refuse_nonempty=not self.overwrite,
                                     hint="pass overwrite=True to replace it")
        sc = self.scenario
        name = backend_for(sc, self.backend_name) if setup.net_file else "none"
        backend = run_backend(name, setup, self.out, record_neighbours_m=self.record_neighbours_m)
        self._backend = backend
        self.done, self.result = False, None
        from vehiclemodel.path import PathCol

        self._ls = float(setup.nom[Nom.LOOKAHEAD_M])
        self._v_ref = lambda s, at=setup.path.at, c=PathCol.VREF_MPS: at(s, c)
        self._gen = episode(setup, backend, stage_period=self._period)
        return self._advance(None)

    def step(self, action: float) -> Observation:
        """Apply the road-wheel angle command ``action`` [rad] (held for ``action_period_s``) and run on to
        the next time the controller is asked; returns its observation. After the run has ended
        (:attr:`done`), the last observation again."""
        if self._gen is None:
            if self.done:
                return self._last
            raise UserError("Env.step() before reset()")
        self._point.mem[external.CMD] = float(action)
        return self._advance(self._point)

    def run(self, controller: Callable[[Observation], float]):
        """Run the whole scenario with ``controller(obs) -> command [rad]``; returns the RunResult."""
        obs = self.reset()
        try:
            while not self.done:
                obs = self.step(controller(obs))
        except BaseException:
            self.close()
            raise
        return self.close()

    def close(self):
        """End the run (a run still going ends as interrupted, its rows kept) and write its folder (with
        ``out``); returns the RunResult (None if the run never started)."""
        if self._gen is not None:
            from .sim.loop import RunInterrupted

            try:
                self._gen.throw(KeyboardInterrupt)
            except RunInterrupted as exc:
                self._finish(exc.rows, exc.summary)
            except StopIteration as stop:
                self._finish(*stop.value)
        return self.result

    def __enter__(self) -> "Env":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self._discard()
        except Exception:
            pass

    # ---------------------------------------------------------------------------------------- internals
    def _discard(self) -> None:
        """Close a run still going without keeping its results (SUMO is closed by the loop's finally)."""
        if self._gen is not None:
            gen, self._gen = self._gen, None
            gen.close()

    def _advance(self, point) -> Observation:
        from .sim.loop import RunInterrupted

        try:
            self._point = next(self._gen) if point is None else self._gen.send(None)
        except StopIteration as stop:
            rows, summary = stop.value
            self._finish(rows, summary)
            return self._last
        except RunInterrupted as exc:
            self._finish(exc.rows, exc.summary)
            raise
        self._last = self._observation(self._point)
        return self._last

    def _observation(self, p) -> Observation:
        """The named observation of a stage point (built every control period: plain floats, no lookups)."""
        o = p.obs.tolist()
        ctx = p.traffic
        e_y, e_psi, s_m = o[Obs.E_Y_M], o[Obs.E_PSI_RAD], o[Obs.S_M]
        return Observation(
            o[Obs.T_S], s_m, e_y, e_psi, e_y + self._ls * math.sin(e_psi), o[Obs.KAPPA_1PM],
            o[Obs.DKAPPA_DS_1PM2], o[Obs.VX_MPS], o[Obs.AX_MPS2], o[Obs.VY_MPS], o[Obs.R_RADPS],
            o[Obs.DELTA_RAD], o[Obs.S_DOT_MPS], self._v_ref(s_m), float(p.v_cap_mps),
            getattr(ctx, "leader_gap_m", math.nan), getattr(ctx, "ttc_s", math.nan),
            o[Obs.PREVIEW_X_M] if self.preview is not None else math.nan,
            o[Obs.PREVIEW_Y_M] if self.preview is not None else math.nan)

    def _finish(self, rows, summary: dict) -> None:
        """The run has ended: its summary header, its folder (with ``out``), the RunResult."""
        from .api import RunResult, _frame
        from .runner import finish_summary, write_run_files

        self._gen, self.done = None, True
        sc, setup = self.scenario, self.setup
        summary = finish_summary(sc, setup, summary, self._backend, controller=f"python:{self.name}")
        if self.out is not None:
            write_run_files(self.out, sc, setup, rows, summary)
            if self.plot:
                from .sim.plots import plot_run

                plot_run(self.out)
        self.result = RunResult(sc, summary, _frame(rows), {}, self.out)
        if not hasattr(self, "_last"):
            self._last = None


__all__ = ["Env", "Observation", "OBS_FIELDS"]
