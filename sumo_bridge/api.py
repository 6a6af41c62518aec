"""The Python API: ``from sumo_bridge import Scenario, run, run_batch, load_study``.

``run`` runs one scenario and returns a :class:`RunResult` (the time series as a pandas DataFrame with the
results schema's column names, the summary, the resolved scenario); ``run_batch`` and ``load_study`` are the
batch machinery of ``lateral-study batch``. ``docs/api.md`` documents them with a runnable example.

Imported lazily by ``sumo_bridge/__init__.py``, so ``import sumo_bridge`` stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from .errors import UserError
from .package_data import check_out_dir, resolve_toml
from .sim.flat import TABLES, is_flat, set_flat
from .sim.loop import RunInterrupted
from .sim.results import TIMESERIES_COLUMNS, TIMESERIES_UNITS
from .sim.scenario import Scenario, load_scenario_toml, scenario_from_mapping

if TYPE_CHECKING:  # the batch machinery is imported when it is used
    from .studies.batch import BatchOutcome
    from .studies.spec import Study


@dataclass(frozen=True)
class RunResult:
    """What :func:`run` returns.

    ``timeseries``: one row per SUMO step, the columns of ``sumo_bridge.sim.results.TIMESERIES_COLUMNS``
    (names carry the unit: ``e_y_m`` [m], ``delta_rad`` [rad]; ``timeseries.attrs["units"]`` maps every
    column to its unit); ``summary``: the run's metrics (``completed``, ``end_reason``, ``max_abs_e_y_m``,
    ...: the keys of ``summary.json``); ``scenario``: the scenario that ran; ``gains``: the controller's
    resolved gains; ``out``: the run folder when one was written, else None.
    """

    scenario: Scenario
    summary: dict
    timeseries: Any  # pandas.DataFrame
    gains: dict
    out: Path | None = None

    @property
    def completed(self) -> bool:
        """Whether the run drove its duration or its whole open route (``summary["completed"]``)."""
        return bool(self.summary.get("completed"))


def _base_mapping(scenario) -> dict:
    if scenario is None:
        return {}
    if isinstance(scenario, Scenario):
        return scenario.asdict()
    if isinstance(scenario, Mapping):
        return dict(scenario)
    if isinstance(scenario, (str, Path)):
        return load_scenario_toml(resolve_toml(scenario, "scenarios")).asdict()
    raise UserError(f"scenario must be a Scenario, a mapping, a TOML path or None, got {type(scenario).__name__}")


def make_scenario(scenario=None, **overrides) -> Scenario:
    """A Scenario from a base and keyword overrides, validated.

    Parameters
    ----------
    scenario : Scenario, mapping, str, Path or None
        The base: a Scenario, a mapping of its fields, a scenario TOML path or the name of a shipped example
        (``"example"``), or None for the defaults.
    **overrides
        Scenario fields (``controller=``, ``duration_s=`` [s], ``traffic=``), ``gains={name: value}`` /
        ``vehicle={name: value}`` / ``plant={name: factor}`` merged into the base's tables, or flat names
        (``**{"vehicle.mass_kg": 1600.0}``). Units are SI, as the names say.

    Returns
    -------
    Scenario

    Raises
    ------
    sumo_bridge.errors.UserError
        An unknown field, a value of the wrong type or out of range.
    """
    m = _base_mapping(scenario)
    for k, v in overrides.items():
        if k in TABLES and isinstance(v, Mapping):
            for name, x in v.items():
                m = set_flat(m, f"{k}.{name}", x)
        elif is_flat(k):
            m = set_flat(m, k, v)
        else:
            m[k] = v
    return scenario_from_mapping(m, where="run()") if m else Scenario()


def _frame(rows):
    import pandas as pd

    df = pd.DataFrame(rows, columns=list(TIMESERIES_COLUMNS))
    df.attrs["units"] = dict(TIMESERIES_UNITS)
    return df


def run(scenario=None, *, backend: str = "libsumo", out: str | Path | None = None, overwrite: bool = False,
        progress: bool = False, plot: bool = True, **overrides) -> RunResult:
    """Run one scenario.

    Parameters
    ----------
    scenario, **overrides
        The scenario, as :func:`make_scenario` takes them.
    backend : str
        ``libsumo`` (default), ``traci`` or ``none`` (offline, no traffic).
    out : str, Path or None
        Also write the run folder there (``timeseries.csv``, ``summary.json``, ``scenario.json`` and, with
        ``plot``, a figure), as ``lateral-study run --out`` does; a non-empty folder needs ``overwrite=True``.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    RunResult
        A diverging run is a result too (``summary["completed"]`` false, with the time and the reason).

    Raises
    ------
    sumo_bridge.errors.UserError
        Bad input (one message, nothing run).
    sumo_bridge.sim.loop.RunInterrupted
        Ctrl-C (a KeyboardInterrupt); its ``result`` is the RunResult so far (``end_reason =
        "interrupted"``), and with ``out`` its files are written too.
    """
    from .runner import run_into_dir, run_scenario, stop_on_signals

    sc = make_scenario(scenario, **overrides)
    folder = None
    try:
        if out is not None:
            folder = check_out_dir(Path(out), refuse_nonempty=not overwrite,
                                   hint="pass overwrite=True to replace it")
            setup, rows, summary = run_into_dir(sc, folder, backend=backend, progress=progress, plot=plot)
        else:
            with stop_on_signals() as stop:
                setup, rows, summary = run_scenario(sc, backend=backend, progress=progress, stop=stop)
    except RunInterrupted as exc:
        gains = exc.setup.gains_dict() if getattr(exc, "setup", None) is not None else {}
        exc.result = RunResult(sc, exc.summary, _frame(exc.rows), gains, folder)
        raise
    return RunResult(sc, summary, _frame(rows), setup.gains_dict(), folder)


def load_study(path: str | Path) -> "Study":
    """A study spec, parsed and validated (``lateral-study batch --dry-run``); nothing is run.

    Parameters
    ----------
    path : str or Path
        A TOML path, or the name of a shipped spec (``"traffic_density"``).

    Returns
    -------
    sumo_bridge.studies.spec.Study
        Its runs (``.runs``), each with its resolved Scenario and run id.
    """
    from .studies.spec import load_study as _load_study

    return _load_study(resolve_toml(path, "studies"))


def run_batch(study: "Study | str | Path", out: str | Path, *, workers: int | None = None,
              backend: str = "process", scheduler=None, resume: bool = False, overwrite: bool = False,
              progress: bool = False) -> "BatchOutcome":
    """Run a study into the folder ``out``, as ``lateral-study batch`` does.

    Parameters
    ----------
    study : Study, str or Path
        A :class:`~sumo_bridge.studies.spec.Study` (:func:`load_study`) or a spec path or name.
    out : str or Path
        The batch folder (``runs.csv``, ``runs/``, ``manifest.json``, ``timing.csv``).
    workers : int or None
        Worker processes (default: the CPU count).
    backend, scheduler, resume, overwrite
        See :func:`sumo_bridge.studies.batch.run_batch`.

    Returns
    -------
    sumo_bridge.studies.batch.BatchOutcome
        The counts; ``.runs()`` reads ``runs.csv`` as a DataFrame.
    """
    from .studies.batch import run_batch as _run_batch
    from .studies.spec import Study

    if not isinstance(study, Study):
        study = load_study(study)
    return _run_batch(study, Path(out), workers=workers, backend=backend, scheduler=scheduler, resume=resume,
                      overwrite=overwrite, progress=progress)


__all__ = ["Scenario", "RunResult", "run", "run_batch", "load_study", "make_scenario", "RunInterrupted"]
