"""The metrics cablecap computes, each declared once.

Every consumer reads this table: :func:`cablecap.metrics.evaluate` (which kernel outputs a
request needs, and the metrics derived from them), :func:`cablecap.workspace.evaluate_grid`
and :mod:`cablecap.store` (names, dtypes, units and long names of the Dataset variables, the
MCS neighbourhood), :mod:`cablecap.controllable_speed` (the variable name of each neighbourhood)
and the CLI (the ``--metrics`` help). Adding a metric is one entry here plus its kernel.

Scopes:

- ``"pose"``: computed pose by pose by the fused kernel of :mod:`cablecap.metrics`, whose
  outputs are the *parts* ``"sets"`` (SEACM and wrench closure, from the facets of the
  available sets) and ``"kappa"``; ``derive`` turns those outputs into the metric.
- ``"grid"``: Algorithm 1 over a whole grid (:mod:`cablecap.controllable_speed`), from SEACM
  and kappa.
- ``"desired"``: conditions that take a desired set (wrenches, accelerations and a speed),
  with a margin variable ``<name>_margin`` beside the boolean.
- ``"clearance"``: the signed clearance of :mod:`cablecap.interference` (cables, links'
  collision shapes, obstacles), pose by pose, and the interference-free condition on it.
- ``"braking"``: the certified braking speed of :mod:`cablecap.braking`, pose by pose from
  the dynamics along straight lines through it (not from the fused kernel), with the
  index of the direction that gave it (``<name>_direction``) beside it.

NaN: a float metric is NaN where the pose could not be evaluated (a cable of zero length, a
non-finite set); a condition is then False and the Dataset's ``valid`` mask says why.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import numpy as np

Scope = Literal["pose", "grid", "desired", "clearance", "braking"]
#: Unit kinds, resolved per robot by :func:`units` (coordinates in m, rad or both).
UnitKind = Literal["accel", "speed", "1/unit", "wrench", "m", "1"]
Raw = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Metric:
    """One metric.

    Attributes
    ----------
    name : its variable name (CLI, Dataset, :func:`cablecap.evaluate`).
    long_name : what it is, with the paper's equation.
    unit : its unit kind (see :func:`units`).
    scope : ``"pose"``, ``"grid"``, ``"desired"``, ``"clearance"`` or ``"braking"`` (see
        the module docstring).
    boolean : a condition (stored as bool; False where the pose is not valid).
    parts : pose scope: the fused kernel's parts it needs (``"sets"``, ``"kappa"``); grid
        scope: the pose metrics it is computed from.
    derive : pose scope: the metric from the kernel's outputs ``seacm``, ``wcw``, ``kappa``
        (arrays ``(...,)``, NaN where not valid); None for an output itself.
    neighbourhood : grid scope: Algorithm 1's neighbourhood, ``"box"`` or ``"ball"``.
    """

    name: str
    long_name: str
    unit: UnitKind
    scope: Scope
    boolean: bool = False
    parts: tuple[str, ...] = ()
    derive: Callable[[Raw], np.ndarray] | None = None
    neighbourhood: Literal["box", "ball"] | None = None


def _condition(test: Callable[[np.ndarray], np.ndarray]) -> Callable[[Raw], np.ndarray]:
    """A condition on SEACM as float (1/0), NaN where SEACM is."""

    def derive(raw: Raw) -> np.ndarray:
        seacm = raw["seacm"]
        return np.where(np.isnan(seacm), np.nan, test(seacm))

    return derive


def _speed_bound(raw: Raw) -> np.ndarray:
    """eq. (14): ||qdot|| < sqrt(SEACM / kappa); zero outside the PCW, inf without Coriolis."""
    seacm = raw["seacm"]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.sqrt(np.maximum(seacm, 0.0) / raw["kappa"])
    return np.where(np.isnan(seacm), np.nan, bound)


_TABLE = (
    Metric(
        "seacm",
        "SEACM: static-equilibrium acceleration capability (eq. 9)",
        "accel",
        "pose",
        parts=("sets",),
    ),
    Metric(
        "kappa",
        "Coriolis bound kappa: ||M^-1 C|| <= kappa ||qdot||^2 (eq. 22)",
        "1/unit",
        "pose",
        parts=("kappa",),
    ),
    Metric(
        "speed_bound",
        "Speed bound sqrt(SEACM / kappa) (eq. 14)",
        "speed",
        "pose",
        parts=("sets", "kappa"),
        derive=_speed_bound,
    ),
    Metric(
        "wcw",
        "Wrench-closure workspace: -L^T positively spans R^d",
        "1",
        "pose",
        boolean=True,
        parts=("sets",),
    ),
    Metric(
        "sw",
        "Static workspace: SEACM >= 0 (eq. 18)",
        "1",
        "pose",
        boolean=True,
        parts=("sets",),
        derive=_condition(lambda s: s >= 0.0),
    ),
    Metric(
        "pcw",
        "Positive-controllable workspace: SEACM > 0 (eq. 17)",
        "1",
        "pose",
        boolean=True,
        parts=("sets",),
        derive=_condition(lambda s: s > 0.0),
    ),
    Metric(
        "mcs",
        "Maximum controllable speed V_max (Algorithm 1, box neighbourhood)",
        "speed",
        "grid",
        parts=("seacm", "kappa"),
        neighbourhood="box",
    ),
    Metric(
        "mcs_ball",
        "Maximum controllable speed V_max (Algorithm 1, ball neighbourhood)",
        "speed",
        "grid",
        parts=("seacm", "kappa"),
        neighbourhood="ball",
    ),
    Metric(
        "clearance",
        "Least signed clearance of cables, links and obstacles (negative: interference)",
        "m",
        "clearance",
    ),
    Metric(
        "ifw",
        "Interference-free workspace: clearance >= 0",
        "1",
        "clearance",
        boolean=True,
    ),
    Metric(
        "braking_mcs",
        "Certified braking MCS (least braking speed over the directions)",
        "speed",
        "braking",
    ),
    Metric(
        "wfw",
        "Wrench-feasible workspace: G + W_d inside W_a (eq. 4)",
        "wrench",
        "desired",
        boolean=True,
    ),
    Metric(
        "dw",
        "Dynamic workspace: A_d available for ||qdot|| <= speed (eq. 12 bound)",
        "accel",
        "desired",
        boolean=True,
    ),
)

#: Every metric by name, in the order of the table.
METRICS: Mapping[str, Metric] = MappingProxyType({m.name: m for m in _TABLE})


def names(scope: Scope | None = None) -> tuple[str, ...]:
    """The metrics' names (of one scope), in the table's order."""
    return tuple(m.name for m in _TABLE if scope is None or m.scope == scope)


def parts(requested: Sequence[str]) -> frozenset[str]:
    """The fused kernel's parts that the pose metrics among ``requested`` need."""
    return frozenset(p for n in requested if METRICS[n].scope == "pose" for p in METRICS[n].parts)


def pose_inputs(requested: Sequence[str]) -> tuple[str, ...]:
    """The pose metrics to evaluate for ``requested``: its own, then what its grid metrics
    are computed from."""
    out = [n for n in requested if METRICS[n].scope == "pose"]
    for n in requested:
        if METRICS[n].scope == "grid":
            out += [p for p in METRICS[n].parts if p not in out]
    return tuple(out)


def by_neighbourhood(shape: str) -> Metric:
    """The grid metric of Algorithm 1 with neighbourhood ``shape``."""
    return next(m for m in _TABLE if m.neighbourhood == shape)


def units(kinds_of_coordinates: Sequence[str]) -> dict[str, str]:
    """Each unit kind as a unit string for a robot whose coordinates are in these units
    (``"m"``, ``"rad"``); mixed coordinates give one unit per kind, ``"m/s^2 | rad/s^2"``."""
    kinds = sorted(set(kinds_of_coordinates))

    def per(suffix: str, inverse: bool = False) -> str:
        return " | ".join(f"1/{u}" if inverse else f"{u}{suffix}" for u in kinds)

    return {
        "accel": per("/s^2"),
        "speed": per("/s"),
        "1/unit": per("", True),
        "wrench": "N | N m" if len(kinds) > 1 else ("N" if kinds == ["m"] else "N m"),
        "m": "m",
        "1": "1",
    }


def readable(unit: str) -> str:
    """A unit string of :func:`units` for people: a mixed unit ``"m/s^2 | rad/s^2"`` reads
    ``"m/s^2 and rad/s^2, mixed"``.

    A metric of a robot with translational and rotational coordinates (the spatial robot's
    x, y, z in m and a, b, c in rad) is the Euclidean norm of one vector holding both kinds
    of component, added as plain numbers (the paper's footnote d): its value is in neither
    unit alone. Other units are returned as they are."""
    parts = unit.split(" | ")
    return unit if len(parts) == 1 else " and ".join(parts) + ", mixed"


#: Every scope a grid evaluates (:func:`cablecap.evaluate_grid`, the store, the CLI).
GRID_SCOPES: tuple[Scope, ...] = ("pose", "grid", "desired", "clearance", "braking")


def unknown(requested: Sequence[str], scopes: tuple[Scope, ...]) -> str | None:
    """An error message naming the metrics of ``requested`` that are not of ``scopes``
    (unknown or not computed here), or None."""
    bad = [n for n in requested if n not in METRICS or METRICS[n].scope not in scopes]
    if not bad:
        return None
    known = ", ".join(m.name for m in _TABLE if m.scope in scopes)
    return f"unknown metric(s) {bad}; known: {known}"
