"""Frozen parameter sets of the plant (SI; the suffix names the unit)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum

G_MPS2 = 9.81  # gravitational acceleration used throughout (docs/model.md 1.1)

TYRE_MODELS = ("linear", "linear-mu", "dugoff")
"""``linear``: F = C alpha (mu ignored); ``linear-mu``: F = mu C alpha (the reading under which the
paper's millimetre errors at mu = 0.1 are possible, docs/model.md errata); ``dugoff``: pure-slip Dugoff with
friction mu (docs/model.md 1.3)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class VehicleParams:
    """Nonlinear single-track plant, Table 1 of the paper (docs/model.md 1.1).

    Cornering stiffnesses are *axle* values (docs/model.md 1.1: C_f / F_zf = 22 /rad is plausible per axle).
    """

    mass_kg: float = 1421.0
    yaw_inertia_kgm2: float = 2570.0
    lf_m: float = 1.20  # CG -> front axle
    lr_m: float = 1.50  # CG -> rear axle
    cf_n_per_rad: float = 170_500.0  # front-axle cornering stiffness
    cr_n_per_rad: float = 137_840.0  # rear-axle cornering stiffness
    front_overhang_m: float = 0.9  # front axle -> front bumper (SUMO's reference point)
    length_m: float = 4.6  # overall length, passed to SUMO's vehicle type
    width_m: float = 1.8

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"vehicle parameter {f.name} must be a finite number > 0, got {v!r}")

    @property
    def wheelbase_m(self) -> float:
        """Wheelbase L = l_f + l_r [m]."""
        return self.lf_m + self.lr_m

    @property
    def cog_to_bumper_m(self) -> float:
        """Distance from the CG to the front-bumper centre, SUMO's position reference [m]."""
        return self.lf_m + self.front_overhang_m

    def axle_loads_n(self) -> tuple[float, float]:
        """Static axle loads (F_zf, F_zr) = m g (l_r, l_f) / L [N]."""
        w = self.mass_kg * G_MPS2 / self.wheelbase_m
        return w * self.lr_m, w * self.lf_m

    def perturbed(self, p: float) -> "VehicleParams":
        """Plant with m, C_f, C_r scaled by (1 + p) (docs/model.md 1.4); I_z stays nominal."""
        if not (math.isfinite(p) and p > -1.0):
            raise ValueError(f"uncertainty must be > -1 (a fraction, e.g. 0.15), got {p!r}")
        return dataclasses.replace(
            self,
            mass_kg=self.mass_kg * (1 + p),
            cf_n_per_rad=self.cf_n_per_rad * (1 + p),
            cr_n_per_rad=self.cr_n_per_rad * (1 + p),
        )


SINGLE_TRACK_LAYOUT: tuple[tuple[str, str], ...] = (
    ("MASS_KG", "mass_kg"), ("IZ_KGM2", "yaw_inertia_kgm2"), ("LF_M", "lf_m"), ("LR_M", "lr_m"),
    ("CF_N_PER_RAD", "cf_n_per_rad"), ("CR_N_PER_RAD", "cr_n_per_rad"),
)
"""The single-track model's parameters, first and in this order in both the plant's parameter array
(:data:`vehiclemodel.dynamics.P`) and the controller's nominal model (:data:`controllers.base.Nom`):
(layout name, :class:`VehicleParams` field)."""


def single_track_layout(name: str, rest: tuple[str, ...]) -> type[IntEnum]:
    """An array layout that starts with :data:`SINGLE_TRACK_LAYOUT` and goes on with ``rest``.

    Parameters
    ----------
    name : str
        The enum's name (``"P"``, ``"Nom"``).
    rest : tuple of str
        The names of the entries after the vehicle's, in order.

    Returns
    -------
    IntEnum
        ``MASS_KG = 0`` ... ``CR_N_PER_RAD = 5``, then ``rest`` from 6 on.
    """
    return IntEnum(name, [n for n, _ in SINGLE_TRACK_LAYOUT] + list(rest), start=0)


def put_single_track(arr, vehicle) -> None:
    """Write a vehicle's :data:`SINGLE_TRACK_LAYOUT` parameters (SI) into the first entries of ``arr``.

    Parameters
    ----------
    arr : numpy.ndarray
        A float64 array laid out by :func:`single_track_layout`; written in place.
    vehicle : VehicleParams or any object with the same fields
        The parameter set (mass [kg], yaw inertia [kg m^2], l_f, l_r [m], C_f, C_r [N/rad]).
    """
    for i, (_name, field) in enumerate(SINGLE_TRACK_LAYOUT):
        arr[i] = getattr(vehicle, field)


@dataclass(frozen=True, slots=True, kw_only=True)
class ActuatorParams:
    """Steering actuator (docs/model.md 4.1, errata E3/E6).

    ``direct``: delta = clip(delta_cmd, +-delta_max) held over the control period (the paper's
    configuration, E3). ``rate``: delta_dot = clip((clip(cmd) - delta)/tau, +-rate_max) (E6: tau <= 5 ms).
    """

    mode: str = "rate"
    delta_max_rad: float = 0.5
    rate_max_radps: float = 0.7
    tau_s: float = 0.005

    def __post_init__(self) -> None:
        if self.mode not in ("direct", "rate"):
            raise ValueError(f"actuator mode must be 'direct' or 'rate', got {self.mode!r}")
        for name in ("delta_max_rad", "rate_max_radps", "tau_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"actuator {name} must be > 0, got {v!r}")
