"""Exact distances between segments and convex shapes, in JAX, vectors component first.

Every function takes points as arrays ``(3, ...)`` (the three coordinates on the first
axis, any batch of pairs and poses after it) and shape parameters broadcastable to them,
and returns ``(...)``. Everything is elementwise and branch-free (``where``), float64, and
differentiable almost everywhere. Where the minimum over a segment's parameter is a
smooth minimum (distances), the closest parameters are held fixed (``stop_gradient``):
the envelope theorem makes that the exact derivative, cheaper than differentiating the
clamping. Inside a box the minimum sits at a kink of the signed distance, which moves
with the segment: there the derivative follows the kink (the closed form is
differentiated). The golden-section kernels hold their deepest point fixed: exact apart,
and inside a cylinder or a mesh only a one-sided derivative (the deepest point is a kink
there too).

Signed distances are negative inside a shape. ``segment_*`` gives the minimum of a shape's
signed distance over the points of a segment: the distance between them when apart, minus
the depth of the segment's deepest point when it enters the shape.

Methods, all exact (no sampling):

- segment-segment: the clamped closest-points algorithm (Ericson, *Real-Time Collision
  Detection*, 5.1.9), robust to parallel segments (any closest pair is taken there);
- segment-box: the squared distance along the segment is piecewise quadratic in its
  parameter, with breakpoints where the segment crosses the box's face planes; the
  minimum of each piece is closed-form. Inside, the signed distance is piecewise linear
  and its minimum lies at one of its kinks (a coordinate crossing 0 or two faces'
  distances equal). The minimum over those 24 candidates is the exact minimum;
- segment-cylinder and segment-convex mesh: golden-section search of the signed distance
  along the segment, which is convex (the signed distance of a convex set is convex) and
  1-Lipschitz, so after :data:`GOLDEN_STEPS` steps the value is within
  ``0.618**GOLDEN_STEPS`` (4e-13) times the segment's length of the minimum: a proven
  stop, not a tolerance test;
- box-box: apart, the closest points of two boxes can be taken on an edge of one of them,
  so the distance is the least of the 24 edge-box distances; overlapping, the separating
  axis theorem's 15 axes give the exact penetration depth (the least translation).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

#: Golden-section steps for the iterated kernels (see the module docstring).
GOLDEN_STEPS = 60

_INVPHI = (np.sqrt(5.0) - 1.0) / 2.0


def dot(a: Array, b: Array) -> Array:
    return jnp.sum(a * b, axis=0)


def norm(v: Array) -> Array:
    """|v| over the first axis, with a zero (not NaN) gradient at v = 0."""
    sq = dot(v, v)
    pos = sq > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def _ratio(num: Array, den: Array) -> Array:
    """num / den, 0 where den is 0."""
    ok = den != 0.0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def point_segment(p: Array, a: Array, b: Array) -> Array:
    """Distance from points p to segments a-b."""
    d = b - a
    t = jax.lax.stop_gradient(jnp.clip(_ratio(dot(p - a, d), dot(d, d)), 0.0, 1.0))
    return norm(p - a - t * d)


def segment_segment(p1: Array, q1: Array, p2: Array, q2: Array) -> Array:
    """Distance between segments p1-q1 and p2-q2 (Ericson 5.1.9, clamped, parallel-safe)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = dot(d1, d1), dot(d2, d2), dot(d2, r)
    c, b = dot(d1, r), dot(d1, d2)
    denom = a * e - b * b
    # Parallel (denom ~ 0 relative to a e): any s is on a closest pair; take s = 0.
    parallel = denom <= 1e-14 * a * e
    s = jnp.where(parallel, 0.0, jnp.clip(_ratio(b * f - c * e, denom), 0.0, 1.0))
    tn = b * s + f
    t = _ratio(tn, e)
    s = jnp.where(t < 0.0, jnp.clip(_ratio(-c, a), 0.0, 1.0), s)
    s = jnp.where(t > 1.0, jnp.clip(_ratio(b - c, a), 0.0, 1.0), s)
    t = jnp.clip(t, 0.0, 1.0)
    s, t = jax.lax.stop_gradient(s), jax.lax.stop_gradient(t)
    return norm(p1 + s * d1 - p2 - t * d2)


def box_sd(p: Array, h: Array) -> Array:
    """Signed distance of axis-aligned boxes of half sizes h (3, ...) centred at 0."""
    q = jnp.abs(p) - h
    return norm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q, axis=0), 0.0)


def segment_box(a: Array, b: Array, h: Array) -> Array:
    """Least signed distance over segments a-b of axis-aligned boxes of half sizes h."""
    d = b - a
    ts = [jnp.zeros_like(a[0]), jnp.ones_like(a[0])]
    # Breakpoints: where a coordinate crosses a face plane.
    cross = [_ratio(sign * h[i] - a[i], d[i]) for i in range(3) for sign in (1.0, -1.0)]
    knots = jnp.sort(jnp.clip(jnp.stack([*ts, *cross]), 0.0, 1.0), axis=0)
    cands = [*ts]
    for k in range(knots.shape[0] - 1):
        lo, hi = knots[k], knots[k + 1]
        mid = a + 0.5 * (lo + hi) * d
        # On this piece each coordinate is beyond +h, beyond -h or between: its excess is
        # a - sign h + t d (or 0), and the squared distance a quadratic in t.
        sign = jnp.where(mid > h, 1.0, jnp.where(mid < -h, -1.0, 0.0))
        alpha, beta = (a - sign * h) * (sign != 0.0), d * (sign != 0.0)
        t = jnp.clip(_ratio(-dot(alpha, beta), dot(beta, beta)), lo, hi)
        cands.append(jnp.where(dot(beta, beta) > 0.0, t, lo))
    # Inside: kinks of max_i |p_i(t)| - h_i.
    cands += [_ratio(-a[i], d[i]) for i in range(3)]
    for i, j in itertools.combinations(range(3), 2):
        for si, sj in itertools.product((1.0, -1.0), repeat=2):
            num = si * a[i] - sj * a[j] - h[i] + h[j]
            cands.append(_ratio(-num, si * d[i] - sj * d[j]))
    # Not held fixed: inside, the minimum sits at a kink, where two faces' distances are
    # equal, and moves with the segment (the envelope theorem does not apply there).
    t = jnp.clip(jnp.stack(cands), 0.0, 1.0)
    p = a[:, None] + t * d[:, None]
    return jnp.min(box_sd(p, h[:, None]), axis=0)


def cylinder_sd(p: Array, length: Array | float, radius: Array | float) -> Array:
    """Signed distance of solid cylinders of axis z from 0 to ``length``."""
    radial = norm(p[:2]) - radius
    axial = jnp.abs(p[2] - 0.5 * length) - 0.5 * length
    q = jnp.stack([radial, axial])
    return norm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q, axis=0), 0.0)


def point_triangles(p: Array, tris: np.ndarray) -> Array:
    """Least distance from points p (3, ...) to the triangles ``tris`` (F, 3, 3)."""
    out = None
    for tri in tris:
        a, b, c = (jnp.asarray(v).reshape((3,) + (1,) * (p.ndim - 1)) for v in tri)
        cross = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        n = jnp.asarray(cross / np.linalg.norm(cross)).reshape(a.shape)
        height = dot(p - a, n)
        foot = p - height * n
        # Inside the triangle when the foot is on the inner side of all three edges.
        inside = jnp.ones_like(height, dtype=bool)
        for u, v in ((a, b), (b, c), (c, a)):
            inside = inside & (dot(jnp.cross(v - u, foot - u, axis=0), n) >= 0.0)
        edges = jnp.minimum(
            jnp.minimum(point_segment(p, a, b), point_segment(p, b, c)), point_segment(p, c, a)
        )
        dist = jnp.where(inside, jnp.abs(height), edges)
        out = dist if out is None else jnp.minimum(out, dist)
    assert out is not None
    return out


def mesh_sd(p: Array, tris: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> Array:
    """Signed distance of a convex polytope: the deepest face plane inside, the nearest
    boundary triangle outside."""
    shape = (len(offsets),) + (1,) * (p.ndim - 1)
    planes = jnp.einsum("fk,k...->f...", jnp.asarray(normals), p) - jnp.asarray(offsets).reshape(
        shape
    )
    inside = jnp.max(planes, axis=0)
    return jnp.where(inside > 0.0, point_triangles(p, tris), inside)


def golden_min(f: Callable[[Array], Array], a: Array, b: Array) -> Array:
    """min over t in [0, 1] of f(a + t (b - a)), f convex along the segment and 1-Lipschitz
    (a signed distance), by :data:`GOLDEN_STEPS` golden-section steps."""
    fn = f
    d = b - a
    lo, hi = jnp.zeros_like(a[0]), jnp.ones_like(a[0])

    def step(_: int, bracket: tuple[Array, Array]) -> tuple[Array, Array]:
        lo, hi = bracket
        x1 = hi - _INVPHI * (hi - lo)
        x2 = lo + _INVPHI * (hi - lo)
        f1, f2 = fn(a + x1 * d), fn(a + x2 * d)
        return jnp.where(f1 <= f2, lo, x1), jnp.where(f1 <= f2, x2, hi)

    lo, hi = jax.lax.fori_loop(0, GOLDEN_STEPS, step, (lo, hi))
    ends = jnp.stack([jnp.zeros_like(lo), 0.5 * (lo + hi), jnp.ones_like(lo)])
    t = jax.lax.stop_gradient(ends)
    values = fn(a[:, None] + t * d[:, None])
    return jnp.min(values, axis=0)


def box_corners(h: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of a box of half sizes h (3,), corner k's signs the bits of k."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    return signs * h


#: The 12 edges of a box, as pairs of :func:`box_corners` indices (corners one bit apart).
BOX_EDGES = np.array(
    [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
)


def sat_depth(ra: Array, ha: Array, rb: Array, hb: Array, delta: Array) -> Array:
    """Greatest separation over the separating axis theorem's 15 axes of two boxes (axes
    the columns of ``ra``, ``rb`` (3, 3, ...), half sizes ``ha``, ``hb`` (3, ...), centre
    offset ``delta`` (3, ...)): positive when apart (a lower bound of the distance),
    minus the penetration depth when overlapping."""
    axes = [ra[:, i] for i in range(3)] + [rb[:, i] for i in range(3)]
    for i in range(3):
        for j in range(3):
            axes.append(jnp.cross(ra[:, i], rb[:, j], axis=0))
    seps = []
    for axis in axes:
        length = norm(axis)
        ok = length > 1e-9
        unit = axis / jnp.where(ok, length, 1.0)
        reach = jnp.sum(jnp.stack([ha[i] * jnp.abs(dot(unit, ra[:, i])) for i in range(3)]), 0)
        reach = reach + jnp.sum(
            jnp.stack([hb[i] * jnp.abs(dot(unit, rb[:, i])) for i in range(3)]), 0
        )
        sep = jnp.abs(dot(unit, delta)) - reach
        # A degenerate cross product (parallel edges) separates nothing the faces miss.
        seps.append(jnp.where(ok, sep, -jnp.inf))
    return jnp.max(jnp.stack(seps), axis=0)
