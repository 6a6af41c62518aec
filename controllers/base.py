"""The lateral-controller interface shared by every law.

A control law is a *pure numba function* with explicit memory::

    step(obs, nom, gains, mem, diag) -> delta_cmd_rad

- ``obs``   float64[N_OBS]: the measurement at this control step, layout :class:`Obs`.
- ``nom``   float64[N_NOM]: the controller's *nominal* vehicle model, layout :class:`Nom`
            (Table-1 values, never the perturbed plant).
- ``gains`` float64[k]:     the law's gains, ``Gains.to_array()`` of its frozen dataclass.
- ``mem``   float64[m]:     the law's memory (integrators, observer state, fuzzy weights).
            It is updated in place: a numba kernel cannot return a fresh tuple per step at
            10 microseconds without allocating, so "memory in, memory out" is one array.
- ``diag``  float64[N_DIAG]: diagnostics written by the law, layout :class:`Diag`. The caller resets it
            to NaN before every call, so a law writes only the diagnostics it has.

The same function runs compiled inside the co-simulation kernel (``sumo_bridge.sim.kernel``) and
through :class:`LateralController`, which gives the ``reset()`` / ``steer(obs)`` object interface for
scripts, tests and new baselines; :func:`nominal_array` builds ``nom`` from any vehicle parameter set, so a
law runs without ``sumo_bridge``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable

import numpy as np


class Obs(IntEnum):
    """Observation layout (all SI)."""

    T_S = 0  # time [s]
    DT_S = 1  # control period [s]
    E_Y_M = 2  # lateral error of the CG, left of path positive [m]
    E_PSI_RAD = 3  # heading error psi - psi_path [rad]
    KAPPA_1PM = 4  # path curvature at the CG projection, left turn positive [1/m]
    DKAPPA_DS_1PM2 = 5  # d kappa / d s [1/m^2]
    VX_MPS = 6  # longitudinal speed [m/s]
    AX_MPS2 = 7  # longitudinal acceleration d vx/dt [m/s^2]
    VY_MPS = 8  # lateral speed (vehicle frame) [m/s]
    R_RADPS = 9  # yaw rate [rad/s]
    DELTA_RAD = 10  # actual road-wheel angle [rad]
    S_DOT_MPS = 11  # path-progress rate ds/dt [m/s]
    S_M = 12  # arc length along the path [m]
    PREVIEW_X_M = 13  # path point at arc distance l_d ahead of the CG projection, vehicle frame (forward)
    PREVIEW_Y_M = 14  # ... and its lateral coordinate (left positive); 0 unless the law asks (Nom.PREVIEW_*)
    PREVIEW_DIST_M = 15  # the l_d used [m]


N_OBS = len(Obs)


Nom = IntEnum("Nom", [
    "MASS_KG", "IZ_KGM2", "LF_M", "LR_M", "CF_N_PER_RAD", "CR_N_PER_RAD",  # the vehicle: NOM_VEHICLE_FIELDS
    "LOOKAHEAD_M",  # L_s of y_L = e_y + L_s sin(e_psi) [m]   (P6)
    "DELTA_MAX_RAD",  # steering limit the law knows about (anti-windup) [rad]
    "USE_BRACKET",  # 1.0: include the known term of (C1) in a_nom
    "PREVIEW_BASE_M",  # preview distance l_d = base + time * v_x [m] (both 0: no preview computed)
    "PREVIEW_TIME_S",  # [s]
], start=0)
"""Nominal control-model layout (what the controller believes): the vehicle's parameters first
(:data:`NOM_VEHICLE_FIELDS`, the Table-1 values, never the perturbed plant), then the law's settings."""

NOM_VEHICLE_FIELDS: tuple[str, ...] = ("mass_kg", "yaw_inertia_kgm2", "lf_m", "lr_m", "cf_n_per_rad", "cr_n_per_rad")
"""The vehicle parameter set's fields at ``Nom.MASS_KG`` ... ``Nom.CR_N_PER_RAD``, in order (SI: kg, kg m^2,
m, m, N/rad, N/rad). The plant's array starts with the same six (``vehiclemodel.params.SINGLE_TRACK_LAYOUT``;
this package does not import the plant's, ``tests/sim/test_summary.py`` checks that the two agree)."""

N_NOM = len(Nom)


class Diag(IntEnum):
    """Diagnostics layout written by every law (NaN where a law has no such quantity)."""

    SIGMA = 0  # sliding variable [m/s]
    D_HAT = 1  # disturbance estimate [m/s]
    THETA_NORM = 2  # norm of the adaptive fuzzy weights [m/s^2]
    AUX = 3  # law-specific (super-twisting integral z, ...), documented per law


N_DIAG = len(Diag)


@dataclass(frozen=True, slots=True)
class LateralObservation:
    """One measurement, the Python-side view of :class:`Obs` (SI units)."""

    t_s: float
    dt_s: float
    e_y_m: float
    e_psi_rad: float
    kappa_1pm: float
    vx_mps: float
    vy_mps: float = 0.0
    r_radps: float = 0.0
    delta_rad: float = 0.0
    dkappa_ds_1pm2: float = 0.0
    ax_mps2: float = 0.0
    s_dot_mps: float | None = None
    s_m: float = 0.0

    def to_array(self) -> np.ndarray:
        """The observation array (layout :class:`Obs`: each field at the entry of its upper-cased name;
        ``s_dot_mps`` None means v_x; the preview entries stay 0)."""
        o = np.zeros(N_OBS)
        for f in dataclasses.fields(self):
            o[Obs[f.name.upper()]] = getattr(self, f.name)
        if self.s_dot_mps is None:
            o[Obs.S_DOT_MPS] = self.vx_mps
        return o


def nominal_array(vehicle, lookahead_m: float, delta_max_rad: float, use_bracket: bool = True) -> np.ndarray:
    """The nominal control-model array (layout :class:`Nom`) of a vehicle parameter set.

    ``vehicle`` is any object with ``mass_kg, yaw_inertia_kgm2, lf_m, lr_m, cf_n_per_rad, cr_n_per_rad``
    (``vehiclemodel.params.VehicleParams``, the paper's Table 1, is one); ``lookahead_m`` is L_s [m],
    ``delta_max_rad`` the steering limit the law knows of, ``use_bracket`` adds the known term of (C1).
    The preview fields stay 0 (no preview) unless the caller sets them.
    """
    nom = np.zeros(N_NOM)
    for i, field in enumerate(NOM_VEHICLE_FIELDS):
        nom[i] = getattr(vehicle, field)
    nom[Nom.LOOKAHEAD_M] = lookahead_m
    nom[Nom.DELTA_MAX_RAD] = delta_max_rad
    nom[Nom.USE_BRACKET] = 1.0 if use_bracket else 0.0
    return nom


def gain_index(gains_cls) -> type[IntEnum]:
    """An IntEnum of a gains dataclass's fields in order (``c_1ps`` -> ``G.C_1PS = 0``): the index of
    each gain in :func:`gains_to_array`, so a compiled law reads ``gains[G.K_MPS2]`` and the layout is
    right by construction."""
    return IntEnum(f"{gains_cls.__name__}Index",
                   [(f.name.upper(), i) for i, f in enumerate(dataclasses.fields(gains_cls))])


def no_memory(gains_arr, nom, obs0) -> np.ndarray:
    """The initial memory of a memoryless law: an empty array."""
    return np.zeros(0)


def gains_to_array(gains) -> np.ndarray:
    """Flatten a frozen gains dataclass to float64, in field order (bools and ints become floats)."""
    return np.array([float(getattr(gains, f.name)) for f in dataclasses.fields(gains)], dtype=np.float64)


def replace_gains(gains, overrides: dict[str, float]):
    """Return ``gains`` with fields replaced; an unknown name raises ``KeyError`` listing the valid ones."""
    names = [f.name for f in dataclasses.fields(gains)]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise KeyError(f"unknown gain(s) {unknown} for {type(gains).__name__}; valid: {names}")
    typed = {}
    for f in dataclasses.fields(gains):
        if f.name in overrides:
            v = overrides[f.name]
            typed[f.name] = type(getattr(gains, f.name))(v)
    return dataclasses.replace(gains, **typed)


@dataclass(frozen=True)
class ControllerSpec:
    """Registry entry: everything the loop needs to run a law.

    ``step`` is the numba-compiled law; ``init_memory(gains_arr, nom_arr, obs0_arr) -> mem`` builds the
    initial memory (it may depend on the first observation, e.g. the DOB's p(0) = -l1 x1(0)); a
    memoryless law leaves it at :func:`no_memory`. ``gains`` maps a configuration name (``paper``,
    ``realistic``) to the default gains dataclass; ``realistic`` is used for any configuration not listed.
    One gains instance instead of a mapping is the default of both configurations.
    """

    name: str
    summary: str
    step: Callable
    gains: dict
    init_memory: Callable = no_memory
    in_paper: bool = True
    preview: Callable | None = None  # gains -> (base_m, time_s) of the path preview the law needs
    # (gains, dt_s, b1_plant, b1_nominal) -> the linearised loop gain of the law's boundary layer over one
    # control period; discrete-time stable below 2 (None: the law has no such bound)
    loop_gain: Callable | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.gains, dict):  # one instance: the same defaults in both configurations
            object.__setattr__(self, "gains", {"paper": self.gains, "realistic": self.gains})

    def default_gains(self, config: str):
        """The law's gains dataclass for a configuration (``realistic`` when it lists none for it)."""
        return self.gains.get(config) or self.gains["realistic"]


class LateralController:
    """Stateful shell around a pure law: ``reset()`` and ``steer(obs)`` (road-wheel angle, rad)."""

    def __init__(self, spec: ControllerSpec, gains, nom: np.ndarray):
        self.spec = spec
        self.name = spec.name
        self.gains = gains
        self.gains_arr = gains_to_array(gains)
        self.nom = np.asarray(nom, dtype=np.float64)
        self.diag = np.full(N_DIAG, np.nan)
        self.mem: np.ndarray | None = None
        self._mem0: np.ndarray | None = None

    def reset(self, obs0: LateralObservation | np.ndarray | None = None) -> None:
        """Restore the initial memory (built from ``obs0``, or from the last reset's observation)."""
        if obs0 is not None:
            o = obs0.to_array() if isinstance(obs0, LateralObservation) else np.asarray(obs0, float)
            self._mem0 = np.asarray(self.spec.init_memory(self.gains_arr, self.nom, o), dtype=np.float64)
        elif self._mem0 is None:
            self._mem0 = np.asarray(
                self.spec.init_memory(self.gains_arr, self.nom, np.zeros(N_OBS)), dtype=np.float64
            )
        self.mem = self._mem0.copy()
        self.diag[:] = np.nan

    def steer(self, obs: LateralObservation | np.ndarray) -> float:
        """One control step: the law's command for ``obs``, its memory and diagnostics updated.

        Parameters
        ----------
        obs : LateralObservation or numpy.ndarray
            The measurement (an array is laid out by :class:`Obs`, SI units); the first call resets the
            memory from it.

        Returns
        -------
        float
            The road-wheel angle command delta_cmd [rad], unclipped (the caller applies the steering limit).
        """
        o = obs.to_array() if isinstance(obs, LateralObservation) else np.asarray(obs, float)
        if self.mem is None:
            self.reset(o)
        self.diag[:] = np.nan  # as the kernel does: a law writes only the diagnostics it has
        return float(self.spec.step(o, self.nom, self.gains_arr, self.mem, self.diag))
