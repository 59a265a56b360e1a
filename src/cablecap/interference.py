"""Cable interference: the signed clearance between cables, links and obstacles, by pose.

For every pair that can interfere, :func:`clearances` gives a signed clearance (m): the
distance between the two bodies when apart, negative when they interpenetrate (minus the
depth of the deepest point). Cables are straight segments between consecutive
attachments (a cable with a base pulley: its straight run from the pulley's tangent
point; the arc on the pulley is not checked), thickened by half their
:attr:`~cablecap.Cable.diameter`. Links carry :attr:`~cablecap.Link.shapes` in their
joint frame and the robot :attr:`~cablecap.Robot.obstacles` in the world frame
(:mod:`cablecap.shapes`). The pairs, built once per robot:

- ``"cable-cable"``: every two segments (of two cables, or two non-consecutive segments
  of one): their distance minus both radii. Two segments that **share an endpoint** (the
  consecutive segments of a cable, two cables on one anchor) are exempt: they touch
  there by design, and a distance cannot say whether they cross.
- ``"cable-link"``: every segment and every link shape: the least signed distance of the
  shape over the segment, minus the cable's radius. A segment **attached** to the
  shape's link leaves from the link, usually from the shape's surface, so it always
  touches it: that pair interferes only when the segment enters the shape's interior
  deeper than :data:`ATTACHED_TOLERANCE`; its value is ``ATTACHED_TOLERANCE`` plus the
  least signed distance (cable radius not counted), negative by how deep the segment
  goes beyond the tolerance.
- ``"cable-obstacle"``: every segment and every obstacle, as for a link shape; a
  segment whose base anchor lies on the obstacle's surface (an anchor on a wall) is
  attached to it, as above.
- ``"link-obstacle"``: every link shape and every obstacle: their distance, or minus
  their penetration depth.

:func:`clearance` is the minimum over the pairs (``+inf`` for a robot with no pair), an
attached pair counting only where it interferes: elsewhere its value (at most the
tolerance) says the cable touches its own anchor's body, not how much room there is, and
would pin the minimum of every robot with a platform shape near 0.
:func:`interference_free` is where the clearance is not negative (touching is not
interfering).

Every value is exact up to rounding, differentiable almost everywhere in q (JAX, float64;
the kernels of :mod:`cablecap._distance`), except for two combinations computed by a
golden-section search with a proven stop (segments against cylinders and convex meshes,
error below 4e-13 of the segment's length). A link shape and an obstacle that are both
among Cylinder, Box and ConvexMesh (a box with a box excepted) have no kernel yet: such a
robot is refused by :func:`clearances` with a :class:`~cablecap.ModelError`. The
derivative is exact wherever the value is smooth, but for a segment inside a cylinder or
a mesh, where it is one-sided (:mod:`cablecap._distance`). Not checked: two links'
shapes against each other, springs, and the wrapped arc on a pulley.

:func:`traced_clearances` is the same computation as a JAX function of q, to
differentiate or to fold into a caller's program; :func:`pairs` lists a robot's pairs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from . import _distance as g
from . import _shape_distance as sd
from . import _soa as s
from ._batch import batched, check_q
from ._errors import InputError, ModelError
from ._jax import float64
from .model import Robot
from .multibody import frames, point
from .shapes import Box, ConvexMesh, Cylinder, Shape, signed_distance

__all__ = [
    "ATTACHED_TOLERANCE",
    "Clearances",
    "Pair",
    "Part",
    "clearance",
    "clearances",
    "interference_free",
    "pairs",
    "traced_clearances",
]

Array = jax.Array

#: How deep (m) a segment may enter a shape it is attached to before it interferes: the
#: attachment itself lies on the shape's surface up to rounding.
ATTACHED_TOLERANCE = 1e-6


class Part(NamedTuple):
    """One side of a pair: ``kind`` ``"segment"`` (``owner`` the cable's name, ``number``
    the segment's, 0 the first, a pulley's run included), ``"shape"`` (``owner`` the
    link's name, ``number`` the shape's in :attr:`Link.shapes`) or ``"obstacle"``
    (``owner`` empty, ``number`` in :attr:`Robot.obstacles`)."""

    kind: str
    owner: str
    number: int

    def __str__(self) -> str:
        if self.kind == "segment":
            return f"cable {self.owner!r} segment {self.number}"
        if self.kind == "shape":
            return f"link {self.owner!r} shape {self.number}"
        return f"obstacle {self.number}"


class Pair(NamedTuple):
    """A pair that can interfere: ``kind`` is ``"cable-cable"``, ``"cable-link"``,
    ``"cable-obstacle"`` or ``"link-obstacle"``, ``a`` and ``b`` its :class:`Part` s;
    ``attached``: a segment and the shape or obstacle it leaves from (module docstring)."""

    kind: str
    a: Part
    b: Part
    attached: bool = False

    def __str__(self) -> str:
        return f"{self.a} / {self.b}"


@dataclass(frozen=True)
class Clearances:
    """Signed clearance of every pair at every pose (:func:`clearances`).

    Attributes
    ----------
    values : array, shape (..., P) — per pose and pair, m; negative where they interfere.
    pairs : the P pairs (:class:`Pair`), in the order of ``values``' last axis.
    """

    values: np.ndarray
    pairs: tuple[Pair, ...]

    def _counted(self) -> np.ndarray:
        """``values`` where they measure a margin: an attached pair touches by design, so
        its value (at most :data:`ATTACHED_TOLERANCE`) counts only where it interferes."""
        attached = np.array([p.attached for p in self.pairs], dtype=bool)
        return np.where(attached & (self.values >= 0.0), np.inf, self.values)

    @property
    def clearance(self) -> np.ndarray:
        """(...,) the least value per pose over the pairs, attached pairs only where they
        interfere; ``+inf`` where nothing counts (no pairs, or attached ones only)."""
        if not self.pairs:
            return np.full(self.values.shape[:-1], np.inf)
        out: np.ndarray = self._counted().min(axis=-1)
        return out

    def worst(self) -> np.ndarray:
        """(...,) index into :attr:`pairs` of the pair giving :attr:`clearance` per pose
        (-1 where nothing counts)."""
        if not self.pairs:
            return np.full(self.values.shape[:-1], -1)
        counted = self._counted()
        out: np.ndarray = np.where(np.isinf(counted.min(axis=-1)), -1, counted.argmin(axis=-1))
        return out


# --------------------------------------------------------------------------- the plan


class _Group(NamedTuple):
    """Segments ``segments`` against one shape: shape ``number`` of link ``link``, or
    obstacle ``number`` for link 0; per segment, whether it is attached to the shape, and
    its radius."""

    link: int
    number: int
    segments: tuple[int, ...]
    attached: tuple[bool, ...]
    radii: tuple[float, ...]


class _Plan(NamedTuple):
    """What a robot's clearance kernel computes: a compilation key made of numbers and
    strings only (shapes named by index), so that its repr is the same in every process
    and the compiled program can be kept on disk (:mod:`cablecap._programs`)."""

    cable_pairs: tuple[tuple[int, int], ...]
    cable_radii: tuple[tuple[float, float], ...]
    groups: tuple[_Group, ...]
    shape_pairs: tuple[tuple[int, int, int], ...]  # link, its shape's index, obstacle
    names: tuple[Pair, ...]


def _shape_of(robot: Robot, link: int, index: int) -> Shape:
    return robot.links[link - 1].shapes[index] if link > 0 else robot.obstacles[index]


_End = tuple[int, tuple[float, ...]]


def _segment_ends(robot: Robot) -> list[tuple[int, tuple[_End, _End]]]:
    """Per segment, in kernel order: its cable and its two ends as (link, joint-frame
    location), a pulley's tangent point as (-1, ())."""
    out: list[tuple[int, tuple[_End, _End]]] = []
    for c, (cable, path) in enumerate(zip(robot.cables, robot.attachment_points(), strict=True)):
        ends: list[_End] = [(k, tuple(loc)) for k, loc in path]
        if cable.pulley is not None:
            ends.insert(0, (-1, ()))
        for a, b in zip(ends, ends[1:], strict=False):
            out.append((c, (a, b)))
    return out


def _segment_parts(robot: Robot, segs: list[tuple[int, tuple[_End, _End]]]) -> tuple[Part, ...]:
    """The :class:`Part` of every segment of ``segs`` (numbered within its cable)."""
    counts: dict[int, int] = {}
    parts = []
    for c, _ in segs:
        parts.append(Part("segment", robot.cables[c].name, counts.get(c, 0)))
        counts[c] = counts.get(c, 0) + 1
    return tuple(parts)


def _same(a: _End, b: _End) -> bool:
    return a[0] == b[0] >= 0 and bool(np.allclose(a[1], b[1], rtol=0.0, atol=1e-12))


def _kernel_exists(shape: Shape, obstacle: Shape) -> bool:
    """Whether a link shape and an obstacle have a kernel: all pairs but a cylinder
    against a box, a cylinder or a mesh."""
    return not (
        isinstance(shape, Cylinder)
        and isinstance(obstacle, Cylinder | Box | ConvexMesh)
        or isinstance(obstacle, Cylinder)
        and isinstance(shape, Box | ConvexMesh)
    )


@functools.lru_cache(maxsize=64)
def _plan(robot: Robot) -> _Plan:
    segs = _segment_ends(robot)
    parts = _segment_parts(robot, segs)
    radius = [robot.cables[c].diameter / 2 for c, _ in segs]
    names: list[Pair] = []
    cable_pairs, cable_radii = [], []
    for i in range(len(segs)):
        for j in range(i + 1, len(segs)):
            if any(_same(x, y) for x in segs[i][1] for y in segs[j][1]):
                continue
            cable_pairs.append((i, j))
            cable_radii.append((radius[i], radius[j]))
            names.append(Pair("cable-cable", parts[i], parts[j]))
    groups = []
    owners: list[tuple[int, Shape, Part]] = [
        (k, sh, Part("shape", lk.name, n))
        for k, lk in enumerate(robot.links, start=1)
        for n, sh in enumerate(lk.shapes)
    ]
    owners += [(0, ob, Part("obstacle", "", n)) for n, ob in enumerate(robot.obstacles)]
    for k, sh, part in owners:
        if not segs:
            break
        if k > 0:
            attached = tuple(any(e[0] == k for e in ends) for _, ends in segs)
        else:  # a base anchor on the obstacle's surface
            attached = tuple(
                any(
                    e[0] == 0 and abs(float(signed_distance(sh, e[1]))) <= ATTACHED_TOLERANCE
                    for e in ends
                )
                for _, ends in segs
            )
        kind = "cable-link" if k > 0 else "cable-obstacle"
        groups.append(_Group(k, part.number, tuple(range(len(segs))), attached, tuple(radius)))
        names += [Pair(kind, p, part, att) for p, att in zip(parts, attached, strict=True)]
    shape_pairs = []
    for k, sh, part in owners:
        if k == 0:
            continue
        for n, ob in enumerate(robot.obstacles):
            if not _kernel_exists(sh, ob):
                raise ModelError(
                    f"robot {robot.name!r}: no clearance kernel for a {type(sh).__name__} "
                    f"(link {robot.links[k - 1].name!r} shape {part.number}) against a "
                    f"{type(ob).__name__} obstacle ({n}) yet; model one of them as a Sphere, "
                    f"Capsule or HalfSpace (or both as boxes)"
                )
            shape_pairs.append((k, part.number, n))
            names.append(Pair("link-obstacle", part, Part("obstacle", "", n)))
    return _Plan(
        tuple(cable_pairs), tuple(cable_radii), tuple(groups), tuple(shape_pairs), tuple(names)
    )


def pairs(robot: Robot) -> tuple[Pair, ...]:
    """The pairs of ``robot`` that can interfere, in the order of :attr:`Clearances.values`."""
    return _plan(robot).names


# --------------------------------------------------------------------------- the kernels


def _pulley_tangent(robot: Robot, c: int, b: Array) -> Array:
    """Where cable c's straight run leaves its base pulley, (3, B), for its first
    attachment at b (3, B) (the geometry of :func:`cablecap.multibody.pulley_length`)."""
    pulley = robot.cables[c].pulley
    assert pulley is not None
    axis = np.asarray(pulley.axis) / np.linalg.norm(pulley.axis)
    r = pulley.radius
    d = b - sd.col(pulley.location, 2)
    along = g.dot(d, sd.col(axis, 2))
    perp = d - along * sd.col(axis, 2)
    rho = g.norm(perp)
    u = perp / jnp.where(rho > 0.0, rho, 1.0)
    x, y = rho - r, along
    t = jnp.sqrt(jnp.maximum(x * x + y * y - r * r, 0.0))
    theta = jnp.arctan2(y, x) + jnp.arctan2(t, r)
    centre = sd.col(pulley.location, 2) + r * u
    return centre + r * (jnp.cos(theta) * u + jnp.sin(theta) * sd.col(axis, 2))


def _placed(
    robot: Robot, qs: list[Array]
) -> tuple[list[Array], list[Array], list[Array], list[Array]]:
    """The bodies in the world at poses ``qs`` (d arrays (B,)): every link's joint-frame
    rotation (3, 3, B) and origin (3, B), base first, and every segment's start and end
    (3, B), in :func:`_segment_ends`' order (a pulley's run from its tangent point)."""
    rots, origins = frames(robot, qs)
    like = qs[0]
    rot = [s.stack_mat(r, like) for r in rots]
    org = [s.stack(o, like) for o in origins]
    starts, ends = [], []
    for c, path in enumerate(robot.attachment_points()):
        pts = [s.stack(point(rots[k], origins[k], loc), like) for k, loc in path]
        if robot.cables[c].pulley is not None:
            pts.insert(0, _pulley_tangent(robot, c, pts[0]))
        starts += pts[:-1]
        ends += pts[1:]
    return rot, org, starts, ends


def _kernel(robot: Robot, q: Array, plan: _Plan) -> Array:
    """Clearances (P, B) at poses q (d, B), batch last.

    The poses and the result are materialized (``optimization_barrier``): callers hand q
    in and take the result out batch first, and XLA fused those transposes into the
    kernel's loops, striding every access (measured 2.3x slower)."""
    rot, org, starts, ends = _placed(robot, list(jax.lax.optimization_barrier(q)))
    out = []
    if plan.cable_pairs:
        a, b = jnp.stack(starts, axis=1), jnp.stack(ends, axis=1)  # (3, S, B)
        i, j = (np.array(ix) for ix in zip(*plan.cable_pairs, strict=True))
        radii = np.asarray(plan.cable_radii).sum(axis=1)[:, None]
        out.append(g.segment_segment(a[:, i], b[:, i], a[:, j], b[:, j]) - radii)
    for grp in plan.groups:
        idx = list(grp.segments)
        a = jnp.stack([starts[k] for k in idx], axis=1)
        b = jnp.stack([ends[k] for k in idx], axis=1)
        if grp.link > 0:
            a, b = (sd.to_link(rot[grp.link], org[grp.link], x) for x in (a, b))
        value = sd.segment_sd(_shape_of(robot, grp.link, grp.number), a, b)
        attached = np.asarray(grp.attached)[:, None]
        radius = np.asarray(grp.radii)[:, None]
        out.append(jnp.where(attached, ATTACHED_TOLERANCE + value, value - radius))
    for k, n_shape, n_obstacle in plan.shape_pairs:
        sh, ob = _shape_of(robot, k, n_shape), _shape_of(robot, 0, n_obstacle)
        out.append(sd.shape_obstacle(sh, rot[k], org[k], ob)[None])
    done: Array = jax.lax.optimization_barrier(jnp.concatenate(out, axis=0))
    return done


# --------------------------------------------------------------------------- the API


@float64
def clearances(robot: Robot, q: ArrayLike) -> Clearances:
    """Signed clearance of every pair that can interfere (module docstring), by pose.

    Parameters
    ----------
    robot : the robot (cable diameters, link shapes, obstacles).
    q : array, shape (..., d) — poses.

    Returns
    -------
    :class:`Clearances` — ``values (..., P)`` in m, negative where a pair interferes,
    and the P ``pairs``.

    Raises
    ------
    ModelError : a link shape and an obstacle of a combination without a kernel.
    """
    qa = check_q(robot, q)
    plan = _plan(robot)
    if not plan.names:
        return Clearances(np.zeros((*qa.shape[:-1], 0)), ())
    values: np.ndarray = batched(robot, _kernel, qa, static=(plan,))
    return Clearances(values, plan.names)


def traced_clearances(robot: Robot, q: Array, *, like: Robot | None = None) -> Array:
    """:func:`clearances`' values as a JAX function of q (..., d) -> (..., P), to trace,
    differentiate (``jax.grad``, ``jax.jacfwd``) or jit inside a caller's program (float64
    must be enabled by the caller). A robot without pairs gives (..., 0).

    ``like``: the validated robot whose pairs to measure, where ``robot`` is a copy of it
    with traced numbers (:meth:`cablecap.design.Design.traced`: its attachments move with
    the design, its structure is ``like``'s)."""
    plan = _plan(robot if like is None else like)
    q = jnp.asarray(q)
    batch = q.shape[:-1]
    if not plan.names:
        return jnp.zeros((*batch, 0), q.dtype)
    flat = q.reshape((-1, q.shape[-1])).T
    values = _kernel(robot, flat, plan)
    return values.T.reshape((*batch, len(plan.names)))


class PathClearance(NamedTuple):
    """The clearance along a sampled path (:func:`along_path`).

    Attributes
    ----------
    s : array, shape (n,) — the path parameter at the samples.
    clearance : array, shape (n,) — the least clearance at each sample (m).
    worst : array of int, shape (n,) — its pair's index in ``pairs`` (-1: none counts).
    between : array, shape (n-1,) — per step, a first-order lower estimate of the least
        clearance between its two samples (m): per pair, ``(c_i + c_i+1 - L h) / 2`` with
        ``h`` the step and ``L`` the larger of the pair's |dc/ds| at the two samples (the
        least a clearance changing no faster than ``L`` can reach), capped by the
        samples' values (and, for two cables, by minus their radii: segments are never
        closer than touching). An estimate, not a bound: the rate may exceed ``L`` inside
        the step; it converges to the least clearance as the steps shrink.
    between_worst : array of int, shape (n-1,) — the pair giving ``between`` per step.
    pairs : the pairs.
    """

    s: np.ndarray
    clearance: np.ndarray
    worst: np.ndarray
    between: np.ndarray
    between_worst: np.ndarray
    pairs: tuple[Pair, ...]

    def first_interference(self) -> tuple[float, Pair, float] | None:
        """The first sample where a pair interferes: ``(s, pair, clearance)``, or None.
        (``between`` is an estimate and decides nothing.)"""
        at = np.flatnonzero(self.clearance < 0.0)
        if not at.size:
            return None
        k = int(at[0])
        return float(self.s[k]), self.pairs[int(self.worst[k])], float(self.clearance[k])


@float64
def along_path(robot: Robot, s: ArrayLike, q: ArrayLike, dq: ArrayLike) -> PathClearance:
    """The clearance along a path sampled at ``s (n,)``: poses ``q (n, d)`` and their
    derivatives ``dq = q'(s) (n, d)`` (the rate of change of every pair is its gradient in
    q, by forward-mode autodiff of :func:`traced_clearances`, times q')."""
    qa = check_q(robot, q)
    sa, dqa = np.asarray(s, dtype=float), np.asarray(dq, dtype=float)
    n = qa.shape[0]
    if qa.ndim != 2 or sa.shape != (n,) or dqa.shape != qa.shape:
        raise InputError(
            f"along_path: expected s (n,), q and dq (n, d), got {sa.shape}, "
            f"{qa.shape} and {dqa.shape}"
        )
    got = clearances(robot, qa)
    if not got.pairs:
        inf, none = np.full(n, np.inf), np.full(n, -1)
        return PathClearance(sa, inf, none, inf[:-1], none[:-1], ())
    grad = np.asarray(jax.vmap(jax.jacfwd(lambda x: traced_clearances(robot, x)))(qa))
    rate = np.abs(np.einsum("npd,nd->np", grad, dqa))  # |dc/ds| per sample and pair
    v, h = got.values, np.diff(sa)[:, None]
    fastest = np.maximum(rate[:-1], rate[1:])
    low = np.minimum(0.5 * (v[:-1] + v[1:] - fastest * h), np.minimum(v[:-1], v[1:]))
    # Two segments are never closer than 0: a cable pair's clearance is at least minus
    # their radii (where they cross, the rate jumps and the estimate alone would overshoot).
    plan = _plan(robot)
    floor = np.full(len(got.pairs), -np.inf)
    floor[: len(plan.cable_pairs)] = -np.sum(np.reshape(plan.cable_radii, (-1, 2)), axis=1)
    low = np.maximum(low, floor)
    attached = np.array([p.attached for p in got.pairs], dtype=bool)
    low = np.where(attached & (low >= 0.0), np.inf, low)  # as in Clearances.clearance
    return PathClearance(
        sa, got.clearance, got.worst(), low.min(axis=1), low.argmin(axis=1), got.pairs
    )


class Placement(NamedTuple):
    """The robot's bodies in the world at one pose (:func:`placement`), as the clearance
    kernel sees them.

    Attributes
    ----------
    segments : array, shape (S, 2, 3) — every cable segment's start and end, m (a
        pulley's straight run from its tangent point).
    parts : the S segments' :class:`Part` s, in the order of ``segments``.
    rotations : array, shape (n + 1, 3, 3) — every link's joint frame in the world, the
        base (identity) first: a link shape's points x are at ``origins[k] +
        rotations[k] @ x``.
    origins : array, shape (n + 1, 3) — those frames' origins, m.
    """

    segments: np.ndarray
    parts: tuple[Part, ...]
    rotations: np.ndarray
    origins: np.ndarray


@float64
def placement(robot: Robot, q: ArrayLike) -> Placement:
    """Where the cable segments and the links' frames are at one pose ``q (d,)``: what
    :func:`clearances` measures, for drawing it (:func:`cablecap.plot.robot`)."""
    qa = check_q(robot, q)
    if qa.shape != (robot.dof,):
        raise InputError(f"q: expected one pose ({robot.dof},), got shape {qa.shape}")
    qs = [jnp.asarray(qa[i : i + 1]) for i in range(robot.dof)]
    rot, org, starts, ends = _placed(robot, qs)
    segments = np.stack([np.stack([a[:, 0], b[:, 0]]) for a, b in zip(starts, ends, strict=True)])
    parts = _segment_parts(robot, _segment_ends(robot))
    return Placement(
        segments.reshape(-1, 2, 3),
        tuple(parts),
        np.stack([np.asarray(r)[..., 0] for r in rot]),
        np.stack([np.asarray(o)[:, 0] for o in org]),
    )


def clearance(robot: Robot, q: ArrayLike) -> np.ndarray:
    """The least signed clearance over every pair (m), shape (...,) for q (..., d):
    negative where something interferes, ``+inf`` for a robot without pairs."""
    return clearances(robot, q).clearance


def interference_free(robot: Robot, q: ArrayLike) -> np.ndarray:
    """bool (...,): no pair interferes (the clearance is not negative)."""
    out: np.ndarray = clearance(robot, q) >= 0.0
    return out
