"""The model's named coefficients: the numbers no paper pins down for a given vehicle.

Pure numerics, no I/O. Each :class:`NamedCoefficient` is one numeric field of
:class:`pipeline.model.HydroModel` under a stable name (the name
``waterentry fit --params`` takes, ``fit.json`` and ``[model] coefficients``
use): its default, unit, where it acts in the equations, the range it may
take and the source of its default. :func:`with_coefficients` gives a
HydroModel with some of them changed; ``simulate_batch(..., coefficients=)``
takes one value per case (Jacobian columns, bootstrap and leave-one-out fits
in one batch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

from pipeline.model.bodies import HydroModel
from pipeline.model.hydro import AXIAL_CD0, ETA_CDC
from pipeline.model.impact import PILEUP_BOUNDS, PILEUP_CONE


@dataclass(frozen=True)
class NamedCoefficient:
    """One named coefficient of the model.

    name : the public name; field : the HydroModel field it sets
    default : its value in every default run; unit : its unit ("1": none)
    bounds : (low, high) it may take (open at 0 for a positive factor)
    description : what it is; acts : the equation terms it enters
    source : where the default comes from
    needs : (HydroModel field, value): the setting without which it has no effect
    """

    name: str
    field: str
    default: float
    unit: str
    bounds: tuple[float, float]
    description: str
    acts: str
    source: str
    needs: tuple[str, object] | None = None

    @property
    def needs_text(self) -> str:
        """The setting it needs as ``field='value'`` ("" when it acts in every model)."""
        return "" if self.needs is None else f"{self.needs[0]}={self.needs[1]!r}"

    def acts_in(self, hydro: HydroModel) -> bool:
        """Whether the coefficient has an effect under ``hydro`` (its ``needs`` met)."""
        return self.needs is None or getattr(hydro, self.needs[0]) == self.needs[1]

    def check(self, value) -> float:
        """``value`` as a float inside the bounds, else ValueError naming the coefficient."""
        if isinstance(value, bool):
            raise ValueError(f"{self.name} must be a number, got {value!r}")
        if not isinstance(value, (int, float)):
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{self.name} must be a number, got {value!r}") from None
        v = float(value)
        lo, hi = self.bounds
        if not (math.isfinite(v) and lo <= v <= hi and (lo > 0 or v > 0)):
            raise ValueError(f"{self.name} must be in [{lo:g}, {hi:g}]"
                             f"{' and > 0' if lo <= 0 else ''}, got {value!r}")
        return v


COEFFICIENTS: dict[str, NamedCoefficient] = {c.name: c for c in (
    NamedCoefficient(
        "crossflow_cd", "eta_cdc", ETA_CDC, "1", (0.0, 5.0),
        "viscous crossflow drag coefficient eta*Cdc of the strip model",
        "strip crossflow force and moment dF = -(1/2) rho eta Cdc 2R |s| s dx (viscous='strip')",
        "Allen & Perkins 1951, NACA Report 1048: eta = 0.68 (L/D = 10), Cdc = 1.2 "
        "(subcritical circular cylinder)", needs=("viscous", "strip")),
    NamedCoefficient(
        "axial_cd", "cd0", AXIAL_CD0, "1", (0.0, 2.0),
        "axial drag coefficient Cd0 on the maximum section pi R_max^2",
        "axial force F_x = -(1/2) rho Cd0 pi R_max^2 |u| u S_wet/S (viscous='strip')",
        "order of magnitude of Hoerner, Fluid-Dynamic Drag (1965), fineness ratio 10 "
        "with base drag", needs=("viscous", "strip")),
    NamedCoefficient(
        "added_mass_scale", "added_mass_scale", 1.0, "1", (0.0, 3.0),
        "multiplier of the sectional added mass rho pi R^2 (strip theory)",
        "lambda_22, lambda_26, lambda_66 (Eq. 13), their rates (Eq. 14) and the base "
        "term; not the buoyancy",
        "1: the 2-D circle in crossflow (Munk 1924 slender-body theory); 3-D and "
        "free-surface effects lower it", needs=("added_mass", True)),
    NamedCoefficient(
        "pileup", "pileup", PILEUP_CONE, "1", PILEUP_BOUNDS,
        "Wagner pile-up factor of the wetted nose length",
        "wetted length of the nose during entry (impact.pileup_wetted_length)",
        "4/pi: axisymmetric Wagner condition for a cone (Shiffman & Spencer 1951); "
        "1 von Karman, pi/2 the 2-D wedge", needs=("entry_model", "wagner")),
)}


def coefficient(name: str) -> NamedCoefficient:
    """The named coefficient ``name``; ValueError listing the names when unknown."""
    try:
        return COEFFICIENTS[name]
    except KeyError:
        raise ValueError(f"unknown model coefficient '{name}'; the named coefficients are "
                         f"{', '.join(COEFFICIENTS)}") from None


def parse_names(text: str) -> list[str]:
    """``"crossflow_cd,axial_cd"`` -> the names, each known and given once (ValueError)."""
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    if not names:
        raise ValueError("no coefficient named")
    for n in names:
        coefficient(n)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"coefficient {', '.join(dup)} named twice")
    return names


def parse_assignments(text: str) -> dict[str, float]:
    """``"crossflow_cd=1.0,axial_cd=0.2"`` -> {name: value}, each checked (ValueError)."""
    out: dict[str, float] = {}
    for item in (s.strip() for s in str(text).split(",")):
        if not item:
            continue
        name, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"'{item}' is not NAME=VALUE")
        c = coefficient(name.strip())
        if c.name in out:
            raise ValueError(f"coefficient {c.name} given twice")
        out[c.name] = c.check(value.strip())
    if not out:
        raise ValueError("no coefficient given")
    return out


def coefficient_values(hydro: HydroModel) -> dict[str, float]:
    """The named coefficients of a HydroModel: {name: value}."""
    return {n: float(getattr(hydro, c.field)) for n, c in COEFFICIENTS.items()}


def with_coefficients(hydro: HydroModel, values: Mapping[str, float]) -> HydroModel:
    """``hydro`` with the named coefficients of ``values`` set (each checked)."""
    changes = {coefficient(n).field: coefficient(n).check(v) for n, v in values.items()}
    return replace(hydro, **changes) if changes else hydro


def inactive(hydro: HydroModel, names) -> list[str]:
    """The names among ``names`` that have no effect under ``hydro`` (their ``needs``
    unmet), e.g. the pile-up factor with the geometric entry model."""
    return [n for n in names if not coefficient(n).acts_in(hydro)]


def list_lines() -> list[str]:
    """``NAME DEFAULT UNIT description`` per coefficient (``waterentry fit --list``)."""
    return [f"{c.name} {c.default:.6g} {c.unit} {c.description}"
            + (f" (only with {c.needs_text})" if c.needs else "") for c in COEFFICIENTS.values()]
