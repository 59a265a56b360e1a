"""Design by gradients: a robot as a pure function of a flat parameter vector, the metrics'
gradients with respect to it, objectives over a task region and their optimisation.

A :class:`Design` names which numbers of a robot vary (its *parameter groups*) and lays
them out in one flat vector ``x (n,)``:

- ``"platform-attachments"``: every attachment on a moving link, its coordinates in the
  attachment's own frame (the link's joint frame or its centre of mass), m;
- ``"base-attachments"``: every attachment on the base (link 0), world frame, m;
- ``"force-max"``: every cable's upper force bound f_max, N. A robot with pose-dependent
  bounds (``Robot.force_bounds``, a function of q) varies one scale factor s_c per cable
  instead, its upper bound becoming f_max(q) s_c (its lower bound f_min(q) kept): x0 = 1,
  the half-width relative (0.2: s_c in [0.8, 1.2]), s_c >= :data:`MIN_SCALE`. A scale
  factor is the natural number to vary there: the bound's shape in q is the actuator's
  (a motor's torque curve, a winch's speed limit), its size is the choice of motor. The
  scaled bound is max(f_max(q) s_c, f_min(q)): the box of s_c cannot see q, and an
  inverted force range, f_max < f_min, would read as the range [f_max, f_min] in the
  support functions; clamped, the cable holds f_min there (and s_c has no gradient);
- ``"masses"``: every link's mass, kg (its inertia is kept: vary ``"inertias"`` too);
- ``"inertias"``: every link's three principal moments of inertia about its centre of
  mass, kg m^2, the principal axes held fixed: for a diagonal tensor (the usual CAD or
  URDF output) the link's own axes, entries Ixx, Iyy, Izz; otherwise the original
  tensor's eigenvectors, entries I1 <= I2 <= I3 at x0, ``I = R diag(I1, I2, I3) R^T``.
  A designer changes how mass is spread, not which way the body's axes point, and the
  three moments are what a valid tensor constrains simply: each >= 0 (the box keeps
  positive ones >= 1e-3 of their start, zero ones >= 0) and each at most the sum of the
  other two (the triangle inequality, which :class:`cablecap.Link` checks). No box can
  keep the triangle inequality (the paper's planar rods, Ixx = Iyy = 1/12, Izz = 0, sit
  on it), so :meth:`Design.robot_at` refuses a vector that breaks it (``InputError``) and
  :func:`optimize` adds it as linear constraints (SLSQP). A planar robot's links turn
  about one axis only, so only that moment (Iyy for ``R_Y`` joints) moves its metrics;
  the others vary for the constraint's sake (raising Iyy of a rod needs Izz raised);
- ``"frame-scale"``: one scalar s multiplying every base (link 0) attachment about the
  world origin, the "how big should the frame be" question with its proportions kept
  (vary ``"base-attachments"`` for the shape; with both, the moved points are scaled).
  x0 = 1, the half-width relative (0.2: s in [0.8, 1.2]), s >= :data:`MIN_SCALE`.
  Springs' base anchors scale with the frame; a robot with pulleys is refused (the
  engine holds a pulley's location as a constant, so it could not scale with a gradient).

Attachments vary on :attr:`Design.axes` only: all three for a spatial robot, the plane of
motion for a planar one (every joint a revolute about one common axis), so a planar design
stays planar. :meth:`Design.robot` maps a concrete ``x`` to a validated :class:`Robot`
(which :func:`cablecap.save` writes); :meth:`Design.traced` maps a traced ``x`` to a robot
whose varied numbers are JAX arrays, so the engine's kernels (which fold a robot's Python
floats as constants while tracing, :mod:`cablecap._soa`) carry them as variables and
``jax.grad`` runs through the dynamics and the facets. Robots with fixed numbers keep
compiling exactly as before: only the varied entries are traced.

Gradients. Every metric here is a minimum over facets (SEACM, eq. 9: the signed distance of
the origin to the facets of A_a(q, 0); the capacity margin, eq. 5; the wrench-closure
margin) or over eigenvalues (kappa, eq. 22). With ``temperature=None`` a metric is the
exact minimum and its gradient the active facet's, correct wherever the minimum is unique.
With a temperature T > 0 the minimum over values v_1..v_K becomes the soft-min

    softmin_T(v) = -T log sum_k exp(-v_k / T),    min(v) - T log K <= softmin_T(v) <= min(v),

a smooth surrogate whose gradient is the softmax(-v/T)-weighted mean of the facets'
gradients: at a tie it tends, as T -> 0, to a convex combination of the tied facets'
gradients, an element of the (Clarke) subdifferential. Its bias is one-sided: it
underestimates the minimum by at most T log K (K the number of valid facets, times the
number of poses for a worst case over a region), and by about T log k when k values tie.

Objectives over a region of poses (:func:`objective`): the worst-case SEACM (a soft-min
over poses and facets), the mean SEACM (mean of the per-pose soft-min), the fraction of
poses with SEACM >= a threshold (smoothed by a logistic function of width T: the hard
fraction's gradient is zero almost everywhere) and the static-workspace fraction (threshold
0, eq. 18). Every objective reports its hard value beside the surrogate.

Optimiser (:func:`optimize`): SciPy's L-BFGS-B on the surrogate, its gradient by JAX, the
parameter boxes as bounds, the temperature lowered in stages (each stage warm-started);
with constraints, which L-BFGS-B cannot take, SciPy's SLSQP: a force budget
(``sum f_max <= budget``, linear), the principal moments' triangle inequality (linear) and
a minimum cable length (``min_cable_length``: per cable, its shortest length over the
region >= the minimum, the lengths by :func:`cablecap.dynamics.cable_jacobian` through
the traced robot, their Jacobian by JAX). Asking for a minimum length switches to SLSQP
rather than refusing: the constraint is the point of asking, and SLSQP on the same
surrogate and gradients is the same method with constraints. The design kept is the
evaluated one with the best *hard* objective among those meeting every constraint. Why
not optax: a design has tens of parameters and each evaluation is a pass over the whole
region, so evaluations are what costs; a quasi-Newton method with a line search needs far
fewer of them than a first-order optax optimiser, takes the boxes as bounds (optax would
need a projection) and has no learning rate to tune per robot and objective; SciPy is
already a dependency.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import _soa as s
from . import sets
from ._design_space import AXES as _AXES
from ._design_space import GROUPS as GROUPS
from ._design_space import OBJECTIVES as OBJECTIVES
from ._design_space import ObjectiveName as ObjectiveName
from ._design_space import check_constraints, check_objective, check_vary
from ._errors import InputError, SolverError
from ._jax import float64
from ._progress import Progress, tell
from ._soa import Mat
from .dynamics import cable_jacobian, force_bounds, mass_and_gravity
from .metrics import accel_set, kappa_kernel
from .model import Attachment, ForceBoundsFn, Mat3, Robot, Vec3

Array = jax.Array

#: The differentiable per-pose metrics of :func:`metric`.
METRICS = ("seacm", "capacity_margin", "wcw_margin", "kappa")

#: Poses per step of the objective's loop over a region: bounds the memory of the
#: reverse pass (its residuals are kept per step), whatever the region's size.
REGION_CHUNK = 2048

#: Relative tolerance of the principal moments' triangle inequality, as
#: :class:`cablecap.Link` validates it (1e-9 of the largest moment).
INERTIA_RTOL = 1e-9

#: The lowest scale factor (``frame-scale``, and ``force-max`` of a robot with
#: pose-dependent bounds) a box reaches, whatever its half-width: a frame shrunk to a point
#: or a cable scaled to no force is not a design.
MIN_SCALE = 1e-3


def _vec(values: Any) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def _unchecked[T](template: T, **changes: object) -> T:
    """A copy of a frozen model object with some fields replaced, *without* its validation:
    the replacements are traced JAX values, which the validation (numpy, floats) cannot
    read. Only :meth:`Design.traced` builds these, from a validated template."""
    obj: T = object.__new__(type(template))
    obj.__dict__.update(template.__dict__)
    obj.__dict__.update(changes)
    return obj


def _principal(inertia: Sequence[Sequence[float]]) -> tuple[Mat3, Vec3, bool]:
    """The principal axes (columns of R) and moments of an inertia tensor, I = R diag(l) R^T;
    a diagonal tensor keeps the link's own axes (R = identity, moments Ixx, Iyy, Izz), so
    its labels and its varied moments are the ones a designer reads off a CAD model."""
    arr = np.asarray(inertia, dtype=float)
    if not np.any(arr - np.diag(np.diag(arr))):
        eye = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        return eye, _vec(np.diag(arr)), True
    moments, axes = np.linalg.eigh(arr)
    rot = (_vec(axes[0]), _vec(axes[1]), _vec(axes[2]))
    return rot, _vec(moments), False


def _tensor(rot: Mat3, moments: Sequence[Any]) -> list[list[Any]]:
    """R diag(moments) R^T, exactly symmetric (the upper triangle mirrored); entries that
    are structurally zero (a diagonal tensor's off-diagonals) stay the Python float 0.0,
    which the engine folds as a constant."""
    out: list[list[Any]] = [[0.0] * 3 for _ in range(3)]
    for a in range(3):
        for b in range(a, 3):
            terms = [rot[a][i] * rot[b][i] for i in range(3)]
            entry: Any = 0.0
            for w, m in zip(terms, moments, strict=True):
                if w != 0.0:
                    entry = entry + w * m
            out[a][b] = out[b][a] = entry
    return out


def _triangle_violation(moments: Sequence[float]) -> float:
    """How far principal moments are from physical: max(-l_min, l_k - l_i - l_j), <= 0
    when every moment is >= 0 and each is at most the sum of the other two."""
    l1, l2, l3 = (float(m) for m in moments)
    return max(-l1, -l2, -l3, l3 - l1 - l2, l2 - l1 - l3, l1 - l2 - l3)


#: One entry of the vector: (group, cable or link index, attachment index, axis index).
type Entry = tuple[str, int, int, int]


@dataclass(frozen=True)
class ScaledForceBounds:
    """A robot's pose-dependent force bounds with each cable's upper bound scaled:
    ``q -> (f_min(q), max(f_max(q) * scales, f_min(q)))``, what :meth:`Design.robot_at`
    gives a robot with a ``force_bounds`` function when ``force-max`` varies. A frozen
    dataclass (not a closure) so that two robots of one design vector compare (and hash)
    equal."""

    bounds: ForceBoundsFn
    scales: tuple[float, ...]

    def __call__(self, q: Any) -> tuple[Any, Any]:
        lo, hi = self.bounds(q)
        return lo, _scaled_upper(lo, hi, jnp.asarray(self.scales))


def _scaled_upper(lo: Any, hi: Any, scales: Array) -> Array:
    """``max(f_max(q) s, f_min(q))``: a scaled upper bound never below the lower one (an
    inverted range would read as the range [f_max, f_min] in the support functions)."""
    return jnp.maximum(jnp.asarray(hi) * scales, jnp.asarray(lo))


@dataclass
class _Fields:
    """The varied numbers of one design vector, by what they change (entries of ``x``:
    floats or traced JAX scalars)."""

    points: dict[tuple[int, int], list[Any]]
    f_max: dict[int, Any]
    masses: dict[int, Any]
    moments: dict[int, list[Any]]
    scale: Any


@dataclass(frozen=True)
class Design:
    """Which numbers of ``robot`` vary, laid out as a flat vector ``x (n,)``.

    Attributes
    ----------
    robot : the original robot (``x0`` is its numbers).
    vary : ``(group, half_width)`` pairs, groups from :data:`GROUPS`: each varied number
        lies in the box ``x0 +- half_width`` (m for attachments, N for ``force-max``, kg
        for ``masses``, kg m^2 for ``inertias``; relative for ``frame-scale`` and for
        ``force-max`` of a robot with pose-dependent bounds, whose numbers are scale
        factors, x0 = 1). Forces stay >= f_min, masses and moments > 0 (a moment of 0
        stays >= 0), scale factors >= :data:`MIN_SCALE`.
    axes : the attachment coordinates that vary (``"xyz"``, ``"xz"``, ...); default the
        plane of motion of a planar robot, else all three.
    entries : derived: per vector entry ``(group, cable or link, attachment, axis)`` (-1
        where not applicable; for ``inertias`` the axis is the principal moment's index),
        groups in :data:`GROUPS` order, then cables, attachments and axes in the robot's
        order.
    principal : derived, per link: the principal axes ``R`` (columns) and moments of its
        inertia, ``I = R diag(moments) R^T`` (``R`` the identity for a diagonal tensor).
    """

    robot: Robot
    vary: tuple[tuple[str, float], ...]
    axes: str | None = None
    entries: tuple[Entry, ...] = field(init=False, repr=False)
    principal: tuple[tuple[Mat3, Vec3, bool], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        vary, axes = check_vary(self.robot, self.vary, self.axes)
        groups = [g for g, _ in vary]
        object.__setattr__(self, "vary", vary)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(
            self, "principal", tuple(_principal(lk.inertia) for lk in self.robot.links)
        )
        entries: list[Entry] = []
        for group in GROUPS:
            if group not in groups:
                continue
            if group in ("platform-attachments", "base-attachments"):
                on_base = group == "base-attachments"
                for c, cable in enumerate(self.robot.cables):
                    for a, att in enumerate(cable.attachments):
                        if (att.link == 0) == on_base:
                            entries += [(group, c, a, _AXES.index(ax)) for ax in axes]
            elif group == "force-max":
                entries += [(group, c, -1, -1) for c in range(self.robot.n_cables)]
            elif group == "masses":
                entries += [(group, k, -1, -1) for k in range(len(self.robot.links))]
            elif group == "inertias":
                entries += [
                    (group, k, -1, i) for k in range(len(self.robot.links)) for i in range(3)
                ]
            else:
                entries.append((group, -1, -1, -1))
        object.__setattr__(self, "entries", tuple(entries))

    @property
    def pose_dependent_bounds(self) -> bool:
        """Whether ``force-max`` varies scale factors of a pose-dependent upper bound."""
        return self.robot.force_bounds is not None and any(g == "force-max" for g, _ in self.vary)

    @property
    def size(self) -> int:
        """Length n of the parameter vector."""
        return len(self.entries)

    @property
    def labels(self) -> tuple[str, ...]:
        """A name per entry, e.g. ``"cable 1 attachment 2 x"``, ``"cable 3 f_max"``,
        ``"link link 1 Iyy"`` (``I1``..``I3`` for a non-diagonal tensor's principal
        moments, ascending), ``"frame scale"``."""
        out = []
        for group, i, a, axis in self.entries:
            if group == "masses":
                out.append(f"link {self.robot.links[i].name} mass")
            elif group == "inertias":
                diagonal = self.principal[i][2]
                name = f"I{_AXES[axis] * 2}" if diagonal else f"I{axis + 1}"
                out.append(f"link {self.robot.links[i].name} {name}")
            elif group == "force-max":
                scale = " scale" if self.pose_dependent_bounds else ""
                out.append(f"{self.robot.cables[i].name} f_max{scale}")
            elif group == "frame-scale":
                out.append("frame scale")
            else:
                out.append(f"{self.robot.cables[i].name} attachment {a + 1} {_AXES[axis]}")
        return tuple(out)

    @property
    def x0(self) -> np.ndarray:
        """The original robot's numbers, shape (n,)."""
        out = []
        for group, i, a, axis in self.entries:
            if group == "masses":
                out.append(self.robot.links[i].mass)
            elif group == "inertias":
                out.append(self.principal[i][1][axis])
            elif group == "force-max":
                out.append(1.0 if self.pose_dependent_bounds else self.robot.cables[i].f_max)
            elif group == "frame-scale":
                out.append(1.0)
            else:
                out.append(self.robot.cables[i].attachments[a].location[axis])
        return np.array(out, dtype=float)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box ``(lower (n,), upper (n,))`` of the vector: ``x0 +- half_width`` per
        group, forces kept >= the cable's f_min, masses and positive moments >= 1e-3 of
        their start (a zero moment >= 0), scale factors >= :data:`MIN_SCALE`. A box cannot
        keep principal moments within the triangle inequality: :func:`optimize` adds it
        as linear constraints and :meth:`robot_at` refuses a vector that breaks it."""
        half = dict(self.vary)
        x0 = self.x0
        h = np.array([half[g] for g, *_ in self.entries])
        lower, upper = x0 - h, x0 + h
        for k, (group, i, _, _) in enumerate(self.entries):
            if group == "force-max" and not self.pose_dependent_bounds:
                lower[k] = max(lower[k], self.robot.cables[i].f_min)
            elif group in ("masses", "inertias"):
                lower[k] = max(lower[k], 1e-3 * x0[k])
            elif group in ("force-max", "frame-scale"):
                lower[k] = max(lower[k], MIN_SCALE)
        return lower, upper

    def _fields(self, x: Any) -> _Fields:
        """The varied numbers of ``x`` by what they change; base attachments already
        multiplied by the frame scale (after ``base-attachments`` moved them)."""
        fields = _Fields({}, {}, {}, {}, None)
        for k, (group, i, a, axis) in enumerate(self.entries):
            if group == "masses":
                fields.masses[i] = x[k]
            elif group == "inertias":
                moments = fields.moments.setdefault(i, list(self.principal[i][1]))
                moments[axis] = x[k]
            elif group == "force-max":
                fields.f_max[i] = x[k]
            elif group == "frame-scale":
                fields.scale = x[k]
            else:
                loc = fields.points.setdefault(
                    (i, a), list(self.robot.cables[i].attachments[a].location)
                )
                loc[axis] = x[k]
        if fields.scale is not None:
            for ci, c in enumerate(self.robot.cables):
                for a, att in enumerate(c.attachments):
                    if att.link == 0:
                        loc = fields.points.get((ci, a), list(att.location))
                        fields.points[(ci, a)] = self._scaled(loc, fields.scale)
        return fields

    @staticmethod
    def _scaled(loc: Sequence[Any], scale: Any) -> list[Any]:
        # A coordinate that is the float 0.0 stays one: the engine folds it as a constant.
        return [v if isinstance(v, float) and v == 0.0 else scale * v for v in loc]

    def _check(self, x: object) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.size,):
            raise InputError(f"design vector: expected shape ({self.size},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("design vector: not finite")
        return arr

    def inertia_violation(self, x: object) -> float:
        """How far the principal moments of ``x`` are from physical, relative to each
        link's largest moment (max over links of :func:`_triangle_violation` / scale):
        <= 0 when valid; -inf without the ``inertias`` group."""
        fields = self._fields(self._check(x))
        worst = -math.inf
        for moments in fields.moments.values():
            scale = max(max(abs(float(m)) for m in moments), 1e-300)
            worst = max(worst, _triangle_violation(moments) / scale)
        return worst

    def robot_at(self, x: object) -> Robot:
        """The validated robot of a concrete vector ``x (n,)`` (what :func:`cablecap.save`
        writes); :class:`InputError` if its principal moments are negative or break the
        triangle inequality, :class:`ModelError` if it is not a valid robot otherwise
        (e.g. coinciding attachments)."""
        arr = self._check(x)
        fields = self._fields(arr)
        r = self.robot
        for k, moments in fields.moments.items():
            scale = max(max(abs(float(m)) for m in moments), 1e-300)
            if _triangle_violation(moments) > INERTIA_RTOL * scale:
                raise InputError(
                    f"design vector: link {r.links[k].name!r} inertias: principal moments "
                    f"{[float(m) for m in moments]} are not physical (each must be >= 0 and "
                    "at most the sum of the other two)"
                )
        scaled_bounds = self.pose_dependent_bounds
        cables = tuple(
            replace(
                c,
                attachments=tuple(
                    Attachment(att.link, _vec(fields.points[(ci, a)]), att.reference)
                    if (ci, a) in fields.points
                    else att
                    for a, att in enumerate(c.attachments)
                ),
                f_max=c.f_max if scaled_bounds else float(fields.f_max.get(ci, c.f_max)),
            )
            for ci, c in enumerate(r.cables)
        )
        links = []
        for k, lk in enumerate(r.links):
            changes: dict[str, Any] = {"mass": float(fields.masses.get(k, lk.mass))}
            varied = fields.moments.get(k)
            # Unchanged moments keep the tensor as given (R diag(l) R^T rounds it).
            if varied is not None and tuple(float(m) for m in varied) != self.principal[k][1]:
                rot = self.principal[k][0]
                changes["inertia"] = tuple(_vec(row) for row in _tensor(rot, varied))
            links.append(replace(lk, **changes))
        springs = r.springs
        if fields.scale is not None:  # springs anchored on the frame move with it
            springs = tuple(
                replace(
                    sp,
                    attachments=tuple(
                        Attachment(0, _vec(self._scaled(a.location, fields.scale)), a.reference)
                        if a.link == 0
                        else a
                        for a in sp.attachments
                    ),
                )
                for sp in r.springs
            )
        force_bounds = r.force_bounds
        if scaled_bounds and r.force_bounds is not None:
            scales = tuple(float(fields.f_max[c]) for c in range(r.n_cables))
            if any(v != 1.0 for v in scales):
                force_bounds = ScaledForceBounds(r.force_bounds, scales)
        return replace(
            r, links=tuple(links), cables=cables, springs=springs, force_bounds=force_bounds
        )

    def traced(self, x: Array) -> Robot:
        """The robot of a traced vector ``x (n,)``, for use inside ``jit``/``grad`` only:
        its varied numbers are the entries of ``x`` (JAX scalars), the others the original
        floats. Not validated and not hashable: never pass it to the public analyses."""
        fields = self._fields(x)
        r = self.robot
        scaled_bounds = self.pose_dependent_bounds
        cables = []
        for ci, c in enumerate(r.cables):
            atts = tuple(
                _unchecked(att, location=tuple(fields.points[(ci, a)]))
                if (ci, a) in fields.points
                else att
                for a, att in enumerate(c.attachments)
            )
            changes: dict[str, object] = {"attachments": atts}
            if ci in fields.f_max and not scaled_bounds:
                changes["f_max"] = fields.f_max[ci]
            cables.append(_unchecked(c, **changes))
        links = []
        for k, lk in enumerate(r.links):
            link_changes: dict[str, object] = {}
            if k in fields.masses:
                link_changes["mass"] = fields.masses[k]
            if k in fields.moments:
                rot = self.principal[k][0]
                link_changes["inertia"] = tuple(
                    tuple(row) for row in _tensor(rot, fields.moments[k])
                )
            links.append(_unchecked(lk, **link_changes) if link_changes else lk)
        robot_changes: dict[str, object] = {"links": tuple(links), "cables": tuple(cables)}
        if fields.scale is not None:  # springs anchored on the frame move with it
            robot_changes["springs"] = tuple(
                _unchecked(
                    sp,
                    attachments=tuple(
                        _unchecked(a, location=tuple(self._scaled(a.location, fields.scale)))
                        if a.link == 0
                        else a
                        for a in sp.attachments
                    ),
                )
                for sp in r.springs
            )
        if scaled_bounds and r.force_bounds is not None:
            base, scales = r.force_bounds, [fields.f_max[c] for c in range(r.n_cables)]

            def bounds(q: Array) -> tuple[Any, Any]:
                lo, hi = base(q)
                return lo, _scaled_upper(lo, hi, jnp.stack(scales))

            robot_changes["force_bounds"] = bounds
        return _unchecked(r, **robot_changes)


def design(
    robot: Robot, vary: Mapping[str, float] | Sequence[tuple[str, float]], axes: str | None = None
) -> Design:
    """A :class:`Design` of ``robot`` varying the groups of ``vary`` (group -> half-width)."""
    pairs = tuple(vary.items()) if isinstance(vary, Mapping) else tuple(vary)
    return Design(robot, pairs, axes)


# ---------------------------------------------------------------------------------------------
# Differentiable per-pose metrics, batch last: q (d, B)
# ---------------------------------------------------------------------------------------------


def _first(x: Array) -> Array:
    return jnp.moveaxis(x, -1, 0)


def _facet_slacks(
    normals: Array,
    valid: Array,
    gens: Array,
    lo: Array,
    hi: Array,
    centre: Array,
    points: Array | None,
) -> tuple[Array, Array]:
    """``h(+-n) - (+-n).p`` for every facet ``+-n`` of {c + G f : lo <= f <= hi} and point
    ``p`` (``(B, P, d)``, the origin when None): shape ``(B, P * 2C)``, with validity."""
    both = jnp.concatenate([normals, -normals], axis=-2)  # (B, 2C, d)
    ok = jnp.concatenate([valid, valid], axis=-1)
    offsets = sets.support_kernel(gens, lo, hi, centre, both)  # (B, 2C)
    if points is None:
        return offsets, ok
    slack = offsets[:, None, :] - jnp.einsum("bpd,bfd->bpf", points, both)
    nb = slack.shape[0]
    return slack.reshape(nb, -1), jnp.broadcast_to(ok[:, None, :], slack.shape).reshape(nb, -1)


def _seacm_facets(robot: Robot, q: Array) -> tuple[Array, Array]:
    """Per pose of ``q (d, B)``, the slack of the origin to every facet of A_a(q, 0)
    (eq. 9): ``(B, 2C)`` and which facets are valid. The facets are the cross-product normals
    of every (d-1)-subset (the construction of :func:`cablecap.sets.facets_kernel`, without
    its SVD: a flat set, which has none of these, is outside what a design can optimise)."""
    accel = accel_set(robot, q)
    gens, lo, hi, centre = accel.generators, accel.lower, accel.upper, accel.centre
    like = q[0]
    g = _first(s.stack_mat(gens, like))  # (B, d, m)
    low, high = _first(jnp.stack(lo)), _first(jnp.stack(hi))
    c = _first(s.stack(centre, like))
    normals, valid = sets.cross_normals(g * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    return _facet_slacks(normals, valid, g, low, high, c, None)


def _capacity_facets(robot: Robot, q: Array, wrenches: Array) -> tuple[Array, Array]:
    """Slack of every desired wrench vertex ``wrenches (P, d)`` to every facet of
    W_a(q) = {-L^T f} (eq. 3), as :func:`cablecap.metrics.capacity_margin` (eq. 5):
    ``(B, 2C P)``."""
    qs = list(q)
    like = qs[0]
    _, jac = cable_jacobian(robot, qs)
    lo, hi = force_bounds(robot, qs)
    gens = -jnp.swapaxes(_first(s.stack_mat(jac, like)), -1, -2)  # (B, d, m)
    low, high = _first(jnp.stack(lo)), _first(jnp.stack(hi))
    normals, valid = sets.cross_normals(gens * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    points = jnp.broadcast_to(wrenches, (gens.shape[0], *wrenches.shape))
    centre = jnp.zeros(gens.shape[:-1], gens.dtype)
    return _facet_slacks(normals, valid, gens, low, high, centre, points)


def _wcw_facets(robot: Robot, q: Array) -> tuple[Array, Array]:
    """The wrench-closure margins sum_i max(0, +-n.g_i) of {G f : 0 <= f <= 1} over the
    facets ``+-n`` of A_a(q, 0) (as :func:`cablecap.metrics.wrench_closure` decides):
    ``(B, 2C)``; > 0 at every facet iff the cables positively span R^d."""
    gens = accel_set(robot, q).generators
    like = q[0]
    g = _first(s.stack_mat(gens, like))
    normals, valid = sets.cross_normals(g, sets.DEFAULT_RTOL)
    zeros = jnp.zeros(g.shape[:-2] + g.shape[-1:], g.dtype)
    return _facet_slacks(normals, valid, g, zeros, zeros + 1.0, zeros[..., : g.shape[-2]], None)


def _eig_radius(a: Mat) -> Array:
    """``max |eigenvalue|`` of symmetric nested-list matrices whose entries are ``(d, B)``
    (or constants), by ``eigvalsh``: differentiable where the extreme eigenvalue is simple,
    unlike the bisection of :func:`cablecap._soa.spectral_radius`."""
    like = next(e for row in a for e in row if not isinstance(e, float))
    mats = jnp.stack([jnp.stack([s.as_array(e, like) for e in row], -1) for row in a], -2)
    eig = jnp.linalg.eigvalsh(mats)  # (d, B, n)
    return jnp.max(jnp.abs(eig), axis=-1)


def _softmin(
    values: Array, valid: Array, temperature: Array | float | None, axis: int | None = -1
) -> Array:
    """min over ``axis`` of the valid values, or their soft-min at ``temperature``."""
    masked = jnp.where(valid, values, jnp.inf)
    if temperature is None:
        return jnp.min(masked, axis=axis)
    return -temperature * jax.nn.logsumexp(-masked / temperature, axis=axis)


def _per_pose(
    robot: Robot, q: Array, name: str, temperature: float | None, wrenches: Array | None
) -> Array:
    """The metric ``name`` at poses ``q (d, B)``: ``(B,)``."""
    if name != "kappa":
        return _softmin(*_facets_of(robot, q, name, wrenches), temperature)
    low = s.cholesky(mass_and_gravity(robot, list(q))[0])
    return kappa_kernel(robot, q, low, radius=_eig_radius)


def _per_design[T](
    d: Design, x: Any, q: Any, fn: Callable[[Robot, Array], T]
) -> tuple[T, tuple[int, ...]]:
    """``fn(robot, poses (d, B))`` (outputs batch first, ``(B, ...)``) for the robot of
    ``x`` ((n,), or (..., n): a design per pose) at the poses ``q (..., d)``; also the batch
    shape."""
    qa = jnp.asarray(q, dtype=jnp.float64)
    if qa.ndim == 0 or qa.shape[-1] != d.robot.dof:
        raise InputError(f"q: trailing size must be d = {d.robot.dof}, got shape {qa.shape}")
    batch = qa.shape[:-1]
    xa = jnp.asarray(x, dtype=jnp.float64)
    if xa.shape != (d.size,) and xa.shape != (*batch, d.size):
        raise InputError(
            f"x: expected shape ({d.size},) or {(*batch, d.size)} (one design per pose), "
            f"got {xa.shape}"
        )
    flat = qa.reshape(-1, qa.shape[-1])
    if xa.ndim > 1 and d.pose_dependent_bounds:
        # A pose-dependent bound is evaluated per pose under the engine's own vmap, which
        # cannot pair a pose with its design's scale factors: map the designs instead.
        def one(xi: Array, qi: Array) -> T:
            out = fn(d.traced(xi), qi[:, None])
            return jax.tree.map(lambda v: v[0], out)

        return jax.vmap(one)(xa.reshape(-1, d.size), flat), batch
    if xa.ndim > 1:
        # One design per pose: the robot's numbers become arrays over the batch, and every
        # kernel, elementwise over the batch (cablecap._soa), gives each pose its own robot.
        xa = xa.reshape(-1, d.size).T
    return fn(d.traced(xa), flat.T), batch


@float64
def metric(
    d: Design,
    x: Any,
    q: Any,
    *,
    name: str = "seacm",
    temperature: Any = None,
    desired_wrenches: Any = None,
) -> Array:
    """A metric of the robot ``d.traced(x)`` at poses ``q``, differentiable in ``x``.

    Parameters
    ----------
    d : the design.
    x : array, shape (n,) or (..., n) — the design vector, one for every pose or one per
        pose (traced under ``jax.grad``, or concrete). With one per pose, the gradient of
        ``metric(...).sum()`` is every pose's own gradient, shape (..., n), in one pass.
    q : array, shape (..., d) — poses.
    name : ``"seacm"`` (eq. 9), ``"capacity_margin"`` (eq. 5, of ``desired_wrenches``
        (P, d), the origin when None),
        ``"wcw_margin"`` (min over facets of sum_i max(0, n.g_i), > 0 iff WCW) or
        ``"kappa"`` (eq. 22).
    temperature : None for the exact minimum over facets (gradient: the active facet's);
        T > 0 (a number or a traced scalar) for the soft-min surrogate (see the module
        docstring; kappa has none).

    Returns
    -------
    array, shape (...,). Differentiable with ``jax.grad``/``jax.jacfwd`` in ``x`` (and q).
    """
    if name not in METRICS:
        raise InputError(f"unknown metric {name!r} (known: {', '.join(METRICS)})")
    wrenches = _wrenches(d, name, desired_wrenches)
    values, batch = _per_design(
        d, x, q, lambda robot, flat: _per_pose(robot, flat, name, temperature, wrenches)
    )
    return values.reshape(batch)


def _facets_of(robot: Robot, q: Array, name: str, wrenches: Array | None) -> tuple[Array, Array]:
    if name == "seacm":
        return _seacm_facets(robot, q)
    if name == "wcw_margin":
        return _wcw_facets(robot, q)
    assert wrenches is not None
    return _capacity_facets(robot, q, wrenches)


def _wrenches(d: Design, name: str, desired_wrenches: Any) -> Array | None:
    """The desired wrench vertices ``(P, d)`` of the capacity margin (the origin if None)."""
    if name != "capacity_margin":
        return None
    w = np.zeros((1, d.robot.dof)) if desired_wrenches is None else desired_wrenches
    out = jnp.atleast_2d(jnp.asarray(w, dtype=jnp.float64))
    if out.ndim != 2 or out.shape[-1] != d.robot.dof:
        raise InputError(f"desired_wrenches: expected shape (P, {d.robot.dof}), got {out.shape}")
    return out


@float64
def facets(
    d: Design, x: Any, q: Any, *, name: str = "seacm", desired_wrenches: Any = None
) -> tuple[Array, Array]:
    """Every facet's value of a minimum-over-facets metric (``"seacm"``: the slack of the
    origin to every facet ``+-n`` of A_a(q, 0); ``"capacity_margin"``: of every desired
    wrench vertex to every facet of W_a; ``"wcw_margin"``), for the robot of ``x`` ((n,)
    or (..., n), as in :func:`metric`) at poses ``q (..., d)``: ``(values (..., K),
    valid (..., K))`` (invalid rows: degenerate subsets); the metric is the minimum of the
    valid values."""
    if name not in METRICS or name == "kappa":
        raise InputError(f"facets: {name!r} is not one of seacm, capacity_margin, wcw_margin")
    wrenches = _wrenches(d, name, desired_wrenches)
    (values, valid), batch = _per_design(
        d, x, q, lambda robot, flat: _facets_of(robot, flat, name, wrenches)
    )
    return values.reshape(*batch, -1), valid.reshape(*batch, -1)


# ---------------------------------------------------------------------------------------------
# Objectives over a region of poses and their optimisation
# ---------------------------------------------------------------------------------------------


def _region_kernel(
    d: Design, kind: str, threshold: float, x: Array, qs: Array, weight: Array, temperature: Array
) -> tuple[Array, Array]:
    """``(surrogate, hard)`` objective of the robot of ``x`` over the poses ``qs (K, d, C)``
    (``weight (K, C)``: 1 for a pose of the region, 0 for padding), both to maximise."""
    robot = d.traced(x)

    def chunk(q: Array) -> tuple[Array, Array]:
        values, valid = _seacm_facets(robot, q)
        return _softmin(values, valid, None), _softmin(values, valid, temperature)

    hard, soft = jax.lax.map(chunk, qs)  # (K, C) each
    real = weight > 0
    count = jnp.sum(weight)
    if kind == "worst-seacm":
        # softmin over poses of the per-pose softmins = one softmin over every (pose, facet).
        return _softmin(soft, real, temperature, axis=None), jnp.min(jnp.where(real, hard, jnp.inf))
    if kind == "mean-seacm":
        return jnp.sum(weight * soft) / count, jnp.sum(weight * hard) / count
    inside = jax.nn.sigmoid((soft - threshold) / temperature)
    return jnp.sum(weight * inside) / count, jnp.sum(weight * (hard >= threshold)) / count


def _per_pose_kernel(d: Design, x: Array, qs: Array) -> Array:
    robot = d.traced(x)
    return jax.lax.map(lambda q: _softmin(*_seacm_facets(robot, q), None), qs)


@functools.cache
def _compiled_region(d: Design, kind: str, threshold: float) -> Callable[..., Any]:
    """The jitted surrogate, exact objective and gradient: one per (design, objective), its
    shapes (the region's chunks) and the temperature traced, so regions of one size and
    every temperature stage share a compilation."""
    kernel = functools.partial(_region_kernel, d, kind, threshold)
    return jax.jit(jax.value_and_grad(kernel, has_aux=True))


@functools.cache
def _compiled_poses(d: Design) -> Callable[..., Any]:
    """The jitted exact SEACM over a region's chunks, one per design."""
    return jax.jit(functools.partial(_per_pose_kernel, d))


def _lengths_kernel(d: Design, x: Array, qs: Array, weight: Array) -> Array:
    """Per cable, its shortest length (m) over the poses ``qs (K, d, C)`` of the robot of
    ``x``: ``(m,)`` (lengths by :func:`cablecap.dynamics.cable_jacobian`, the Jacobian
    itself unused and dropped by XLA)."""
    robot = d.traced(x)

    def chunk(q: Array) -> Array:
        lengths, _ = cable_jacobian(robot, list(q))
        return jnp.stack([s.as_array(v, q[0]) for v in lengths])  # (m, C)

    per = jax.lax.map(chunk, qs)  # (K, m, C)
    return jnp.min(jnp.where(weight[:, None, :] > 0, per, jnp.inf), axis=(0, 2))


@functools.cache
def _compiled_lengths(d: Design) -> Callable[..., Any]:
    """The jitted shortest length per cable over a region and its Jacobian ``(m, n)`` in
    the design (the active pose's gradient: a minimum over poses), one per design."""
    kernel = functools.partial(_lengths_kernel, d)
    return jax.jit(lambda x, qs, w: (kernel(x, qs, w), jax.jacrev(kernel)(x, qs, w)))


@dataclass(frozen=True)
class RegionObjective:
    """An objective over a region of poses, to maximise (see :func:`objective`).

    Attributes
    ----------
    design : the design.
    kind : one of :data:`OBJECTIVES`.
    poses : array, shape (N, d) — the region.
    threshold : the SEACM threshold of ``"seacm-fraction"`` (0 for ``"sw-fraction"``).
    """

    design: Design
    kind: str
    poses: np.ndarray
    threshold: float = 0.0
    _chunked: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.poses.shape[0]
        size = min(REGION_CHUNK, 1 << max(0, n - 1).bit_length())
        steps = -(-n // size)
        padded = np.concatenate([self.poses, np.repeat(self.poses[:1], steps * size - n, 0)])
        qs = np.ascontiguousarray(padded.reshape(steps, size, -1).transpose(0, 2, 1))
        weight = (np.arange(steps * size) < n).astype(float).reshape(steps, size)
        object.__setattr__(self, "_chunked", (qs, weight))

    @float64
    def surrogate(self, x: object, temperature: float) -> tuple[float, np.ndarray, float]:
        """``(surrogate value, its gradient (n,), hard value)`` at the design vector ``x``."""
        qs, weight = self._chunked
        (soft, hard), grad = _compiled_region(self.design, self.kind, self.threshold)(
            jnp.asarray(x, jnp.float64), qs, weight, jnp.float64(temperature)
        )
        return float(soft), np.asarray(grad), float(hard)

    @float64
    def seacm(self, x: object) -> np.ndarray:
        """The exact SEACM at every pose of the region, shape (N,)."""
        qs, _ = self._chunked
        out = np.asarray(_compiled_poses(self.design)(jnp.asarray(x, jnp.float64), qs))
        return out.reshape(-1)[: self.poses.shape[0]]

    @float64
    def shortest_cables(self, x: object) -> tuple[np.ndarray, np.ndarray]:
        """Per cable, its shortest length over the region at ``x`` (m), ``(m,)``, and the
        Jacobian of those lengths in the design, ``(m, n)``."""
        qs, weight = self._chunked
        lengths, jac = _compiled_lengths(self.design)(jnp.asarray(x, jnp.float64), qs, weight)
        return np.asarray(lengths), np.asarray(jac)

    def hard(self, x: object) -> float:
        """The exact (hard-min, indicator) objective at ``x``."""
        return reduce_objective(self.kind, self.seacm(x), self.threshold)


def reduce_objective(kind: str, seacm_values: np.ndarray, threshold: float = 0.0) -> float:
    """The exact objective ``kind`` of SEACM values over a region ``(N,)``: their minimum,
    mean, or the fraction >= ``threshold`` (0 for ``"sw-fraction"``, eq. 18)."""
    v = np.asarray(seacm_values, dtype=float).reshape(-1)
    if kind == "worst-seacm":
        return float(np.min(v))
    if kind == "mean-seacm":
        return float(np.mean(v))
    return float(np.mean(v >= (0.0 if kind == "sw-fraction" else threshold)))


def objective(
    d: Design, region: object, kind: str = "worst-seacm", *, threshold: float = 0.0
) -> RegionObjective:
    """An objective over ``region`` (poses ``(..., d)``, or a :class:`cablecap.Grid`).

    ``kind``: ``"worst-seacm"`` (min over the poses), ``"mean-seacm"``, ``"seacm-fraction"``
    (fraction of poses with SEACM >= ``threshold``) or ``"sw-fraction"`` (threshold 0: the
    static-workspace fraction, eq. 18). Its :meth:`~RegionObjective.surrogate` at a
    temperature T is the smooth version (soft-min over facets and poses; a logistic step of
    width T for the fractions), its :meth:`~RegionObjective.hard` the exact value.
    """
    check_objective(kind)
    points = region.points() if hasattr(region, "points") else region
    poses = np.asarray(points, dtype=float)
    if poses.ndim == 0 or poses.shape[-1] != d.robot.dof:
        raise InputError(f"region: poses must have shape (..., {d.robot.dof}), got {poses.shape}")
    poses = poses.reshape(-1, d.robot.dof)
    if poses.shape[0] == 0 or not np.all(np.isfinite(poses)):
        raise InputError("region: needs at least one pose, all finite")
    if not math.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {threshold}")
    if kind == "sw-fraction":
        threshold = 0.0
    return RegionObjective(d, kind, poses, float(threshold))


@dataclass(frozen=True)
class Step:
    """One evaluation of the optimiser: ``hard`` and ``surrogate`` objective values at
    ``temperature``."""

    hard: float
    surrogate: float
    temperature: float


@dataclass(frozen=True)
class DesignResult:
    """The outcome of :func:`optimize`.

    Attributes
    ----------
    x : array, shape (n,) — the best design found (best hard objective evaluated).
    robot : its validated robot.
    before, after : the hard objective at ``x0`` and at ``x``.
    history : every evaluation, in order.
    temperatures : the temperature of each stage.
    message : the last stage's optimiser message.
    min_cable_length : the constraint's minimum length, m (None without it).
    shortest_cables : with it, per cable its shortest length over the region at ``x``
        (m), shape (m,).
    """

    x: np.ndarray
    robot: Robot
    before: float
    after: float
    history: tuple[Step, ...]
    temperatures: tuple[float, ...]
    message: str
    min_cable_length: float | None = None
    shortest_cables: np.ndarray | None = None


def default_temperatures(obj: RegionObjective, x: object) -> tuple[float, ...]:
    """Three stages, each a third of the last, starting from a tenth of the SEACM scale of
    the region at ``x`` (the worst case's magnitude for ``"worst-seacm"``, the median
    |SEACM| otherwise): wide enough that the first stage sees many poses' facets, narrow
    enough at the end that the surrogate's bias (<= T log K) is a small part of it."""
    values = obj.seacm(x)
    finite = np.abs(values[np.isfinite(values)])
    scale = float(np.median(finite)) if finite.size else 1.0
    if obj.kind == "worst-seacm" and finite.size:
        scale = max(float(abs(np.min(values))), 1e-3 * scale)
    scale = scale if scale > 0 else 1.0
    return tuple(0.1 * scale / 3**k for k in range(3))


#: Slack an evaluated design may have in a constraint and still be kept, relative to the
#: constraint's scale (the budget, the minimum length, a link's largest moment): SLSQP
#: meets its constraints to about this, and a nanometre or a 1e-9 N is no design change.
FEASIBILITY_RTOL = 1e-9


def _triangle_rows(d: Design, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The linear constraints ``A x >= 0`` that keep every varied link's principal moments
    within the triangle inequality l_i + l_j - l_k >= 0, rows ``(r, n)``: only those the box
    can break (lower_i + lower_j < upper_k; the box already keeps the moments >= 0)."""
    rows = []
    for k in range(len(d.robot.links)):
        at = [j for j, (g, i, _, _) in enumerate(d.entries) if g == "inertias" and i == k]
        if not at:
            continue
        for big in range(3):
            pair = [at[a] for a in range(3) if a != big]
            if lower[pair].sum() < upper[at[big]]:
                row = np.zeros(d.size)
                row[pair] = 1.0
                row[at[big]] = -1.0
                rows.append(row)
    return np.array(rows).reshape(-1, d.size)


def optimize(
    obj: RegionObjective,
    x0: object = None,
    *,
    temperatures: Sequence[float] | None = None,
    max_iter: int = 40,
    force_budget: float | None = None,
    min_cable_length: float | None = None,
    progress: Progress | None = None,
) -> DesignResult:
    """Maximise ``obj`` over the design's box by SciPy's L-BFGS-B on the surrogate, one
    run per temperature (warm-started), gradients by JAX; SciPy's SLSQP instead (L-BFGS-B
    takes bounds only) when there are constraints: a force budget, a minimum cable length,
    or principal moments (``inertias``) whose box can break the triangle inequality.

    Parameters
    ----------
    obj : the objective (:func:`objective`).
    x0 : array, shape (n,) — the start (default: the robot's own numbers).
    temperatures : the surrogate's temperature per stage (default
        :func:`default_temperatures`).
    max_iter : optimiser iterations per stage.
    force_budget : the total of the varied f_max, N (needs the ``force-max`` group of a
        robot with constant force bounds).
    min_cable_length : m, > 0: every cable's length at every pose of the region stays >=
        this (a cable too short to reel, a platform too close to the frame). One
        inequality per cable, its shortest length over the region minus the minimum; its
        Jacobian by JAX (the shortest pose's gradient). It holds at the region's poses,
        not between them; the start need not meet it.
    progress : called as ``progress(stage, done, total)`` (:mod:`cablecap._progress`): the
        start's objective, then each stage's evaluations as they happen (their number is
        not known in advance: ``total`` is None).

    Returns
    -------
    DesignResult, the design kept being the evaluated one with the best hard objective
    among those meeting every constraint (to :data:`FEASIBILITY_RTOL`); :class:`SolverError`
    if none gave a finite objective.
    """
    import scipy.optimize

    d = obj.design
    lower, upper = d.bounds
    start = d.x0 if x0 is None else d._check(x0)
    start = np.clip(start, lower, upper)
    forces = np.array([g == "force-max" for g, *_ in d.entries])
    check_constraints(
        d.robot, [g for g, _ in d.vary], force_budget, min_cable_length, start[forces]
    )
    tell(progress, "start objective")
    stages = tuple(float(t) for t in (temperatures or default_temperatures(obj, start)))
    if not stages or not all(math.isfinite(t) and t > 0 for t in stages):
        raise InputError(f"temperatures must be positive, got {stages}")
    constraints: list[dict[str, Any]] = []
    # Whether an evaluated design meets every constraint: only those are kept.
    checks: list[Callable[[np.ndarray], bool]] = []
    if force_budget is not None:
        budget = float(force_budget)
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: budget - x[forces].sum(),
                "jac": lambda x: -forces.astype(float),
            }
        )
        checks.append(lambda x: x[forces].sum() <= budget + FEASIBILITY_RTOL * abs(budget))
    triangle = _triangle_rows(d, lower, upper)
    if triangle.size:
        d.robot_at(start)  # InputError naming the link if the start's moments are not physical
        constraints.append(
            {"type": "ineq", "fun": lambda x: triangle @ x, "jac": lambda x: triangle}
        )
        checks.append(lambda x: d.inertia_violation(x) <= INERTIA_RTOL)
    if min_cable_length is not None:
        shortest = float(min_cable_length)
        last: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

        def lengths(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # SLSQP asks for the values and the Jacobian separately, at the same x.
            key = np.asarray(x, dtype=float).tobytes()
            if key not in last:
                last.clear()
                last[key] = obj.shortest_cables(x)
            return last[key]

        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: lengths(x)[0] - shortest,
                "jac": lambda x: lengths(x)[1],
            }
        )
        checks.append(lambda x: bool(lengths(x)[0].min() >= shortest * (1 - FEASIBILITY_RTOL)))
    history: list[Step] = []
    best = (-math.inf, start)
    before = obj.hard(start)
    message = ""
    x = start
    for k, temperature in enumerate(stages):
        stage = f"stage {k + 1}/{len(stages)} (T = {temperature:.3g}), evaluations"
        tell(progress, stage, 0, None)
        evaluations = 0

        def fun(
            v: np.ndarray, t: float = temperature, stage: str = stage
        ) -> tuple[float, np.ndarray]:
            nonlocal best, evaluations
            soft, grad, hard = obj.surrogate(v, t)
            history.append(Step(hard, soft, t))
            evaluations += 1
            tell(progress, stage, evaluations, None)
            if math.isfinite(hard) and hard > best[0] and all(ok(v) for ok in checks):
                best = (hard, np.array(v))
            if not math.isfinite(soft):  # a pose without a valid facet: step back
                return math.inf, np.zeros_like(v)
            return -soft, -grad

        result = scipy.optimize.minimize(
            fun,
            x,
            jac=True,
            method="SLSQP" if constraints else "L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
            constraints=constraints,
            options={"maxiter": max_iter},
        )
        x = np.clip(result.x, lower, upper)
        message = str(result.message)
    if not math.isfinite(best[0]):
        why = " meeting every constraint" if checks else ""
        raise SolverError(
            f"design optimisation ({obj.kind}): no finite objective{why} was evaluated"
        )
    x_best = best[1]
    robot = d.robot_at(x_best)
    lengths_at = None if min_cable_length is None else obj.shortest_cables(x_best)[0]
    return DesignResult(
        x_best,
        robot,
        before,
        obj.hard(x_best),
        tuple(history),
        stages,
        message,
        None if min_cable_length is None else float(min_cable_length),
        lengths_at,
    )
