"""A design: which of a robot's numbers vary (parameter groups), their box, and the robot
rebuilt from a parameter vector (traced, so the metrics differentiate through it)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._design_space import AXES as _AXES
from .._design_space import GROUPS, check_vary
from .._errors import InputError
from .._values import Vec3
from ..model import Attachment, ForceBoundsFn, Mat3, Robot

Array = jax.Array


#: :class:`cablecap.Link` validates it (1e-9 of the largest moment).
INERTIA_RTOL = 1e-9

#: The lowest scale factor (``frame-scale``, and ``force-max`` of a robot with
#: pose-dependent bounds) a box reaches, whatever its half-width: a frame shrunk to a point
#: or a cable scaled to no force is not a design.
MIN_SCALE = 1e-3


def _vec(values: Any) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def unchecked[T](template: T, **changes: object) -> T:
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
                unchecked(att, location=tuple(fields.points[(ci, a)]))
                if (ci, a) in fields.points
                else att
                for a, att in enumerate(c.attachments)
            )
            changes: dict[str, object] = {"attachments": atts}
            if ci in fields.f_max and not scaled_bounds:
                changes["f_max"] = fields.f_max[ci]
            cables.append(unchecked(c, **changes))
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
            links.append(unchecked(lk, **link_changes) if link_changes else lk)
        robot_changes: dict[str, object] = {"links": tuple(links), "cables": tuple(cables)}
        if fields.scale is not None:  # springs anchored on the frame move with it
            robot_changes["springs"] = tuple(
                unchecked(
                    sp,
                    attachments=tuple(
                        unchecked(a, location=tuple(self._scaled(a.location, fields.scale)))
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
        return unchecked(r, **robot_changes)


def design(
    robot: Robot, vary: Mapping[str, float] | Sequence[tuple[str, float]], axes: str | None = None
) -> Design:
    """A :class:`Design` of ``robot`` varying the groups of ``vary`` (group -> half-width)."""
    pairs = tuple(vary.items()) if isinstance(vary, Mapping) else tuple(vary)
    return Design(robot, pairs, axes)


# ---------------------------------------------------------------------------------------------
# Differentiable per-pose metrics, batch last: q (d, B)
# ---------------------------------------------------------------------------------------------
