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
- segment-box: the squared distance along the segment is convex and piecewise quadratic
  in its parameter, with knots where the segment crosses the box's face planes; the sign
  of its derivative at the knots brackets the minimizer in one piece, whose minimum is
  closed-form. Inside, the signed distance is the upper envelope of six lines, whose
  least value is the greatest over 9 rising-falling pairs of their crossing (Helly's
  theorem in one dimension): exact;
- segment-cylinder and segment-convex mesh: golden-section search of the signed distance
  along the segment, which is convex (the signed distance of a convex set is convex) and
  1-Lipschitz, so after :data:`GOLDEN_STEPS` steps the value is within
  ``0.618**GOLDEN_STEPS`` (4e-13) times the segment's length of the minimum: a proven
  stop, not a tolerance test;
- box-box (:mod:`cablecap.interference`): apart, a closest pair of two boxes can be taken
  on an edge of the first or at a corner of the second, so the distance is the least of
  12 edge-box and 8 point-box distances; overlapping, the separating axis theorem's 15
  axes give the exact penetration depth (the least translation), :func:`sat_depth`.

Speed (XLA's CPU backend, measured by its cost analysis): the hot kernels,
:func:`segment_segment` and :func:`segment_box`, materialize their inputs
(``optimization_barrier``) and then work coordinate by coordinate. XLA's fusion
recomputes a fused producer for every slice taken of it, and a reduction over the size-3
axis ends a fusion: the first form moved 128 KB per pose of the benchmark robot
(``benchmarks/bench_interference.py``), this one 15 KB, at 4 times the speed.
"""

from __future__ import annotations

import functools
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
    """a . b over the first axis. A reduction, not three products written out: XLA's CPU
    fusion duplicates an elementwise producer into each consumer, and the written-out form
    recomputed the shared terms (measured 10x slower on segment_box); a reduction is a
    boundary that keeps each term computed once."""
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
    """Distance between segments p1-q1 and p2-q2 (Ericson 5.1.9, clamped, parallel-safe),
    coordinate by coordinate on materialized inputs (see :func:`segment_box`)."""
    p1, q1, p2, q2 = jax.lax.optimization_barrier((p1, q1, p2, q2))
    d1 = [q1[k] - p1[k] for k in range(3)]
    d2 = [q2[k] - p2[k] for k in range(3)]
    r = [p1[k] - p2[k] for k in range(3)]

    def dot3(x: list[Array], y: list[Array]) -> Array:
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    a, e, f = dot3(d1, d1), dot3(d2, d2), dot3(d2, r)
    c, b = dot3(d1, r), dot3(d1, d2)
    denom = a * e - b * b
    # Parallel (denom ~ 0 relative to a e): any s is on a closest pair; take s = 0.
    parallel = denom <= 1e-14 * a * e
    s = jnp.where(parallel, 0.0, jnp.clip(_ratio(b * f - c * e, denom), 0.0, 1.0))
    t = _ratio(b * s + f, e)
    s = jnp.where(t < 0.0, jnp.clip(_ratio(-c, a), 0.0, 1.0), s)
    s = jnp.where(t > 1.0, jnp.clip(_ratio(b - c, a), 0.0, 1.0), s)
    t = jnp.clip(t, 0.0, 1.0)
    s, t = jax.lax.stop_gradient(s), jax.lax.stop_gradient(t)
    gap = [r[k] + s * d1[k] - t * d2[k] for k in range(3)]
    sq = dot3(gap, gap)
    pos = sq > 0.0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def box_sd(p: Array, h: Array) -> Array:
    """Signed distance of axis-aligned boxes of half sizes h (3, ...) centred at 0."""
    q = jnp.abs(p) - h
    return norm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q, axis=0), 0.0)


def segment_box(a: Array, b: Array, h: Array, inside: bool = True) -> Array:
    """Least signed distance over segments a-b of axis-aligned boxes of half sizes h.

    Apart: the squared distance f(t) along the segment is convex, C1 and quadratic
    between the knots where a coordinate crosses a face plane; f' is monotone, so the
    minimizer lies between the last knot where f' <= 0 and the first where f' > 0 (no
    sorting), where the quadratic's minimum is closed-form. Inside: the signed distance
    is max_i |p_i(t)| - h_i, the upper envelope of six lines, least where a rising line
    crosses a falling one or at an end. ``inside=False`` skips the second part (for
    segments known to be apart).

    Written coordinate by coordinate on materialized inputs: XLA's CPU fusion recomputes
    a fused producer for every slice taken of it, so the inputs are materialized once
    (``optimization_barrier``) and every later operation is elementwise, one loop."""
    a, b, h = jax.lax.optimization_barrier((a, b, jnp.broadcast_to(h, a.shape)))
    ax, dx, hx = [a[i] for i in range(3)], [b[i] - a[i] for i in range(3)], [h[i] for i in range(3)]
    zero, one = jnp.zeros_like(ax[0]), jnp.ones_like(ax[0])
    # Reciprocals once (a zero direction gives 0: a spurious knot at t = 0).
    inv = [_ratio(one, dx[i]) for i in range(3)]
    knots = [zero, one]
    knots += [jnp.clip((sg * hx[i] - ax[i]) * inv[i], 0.0, 1.0) for i in range(3) for sg in (1, -1)]

    def excess(t: Array, i: int) -> Array:
        p = ax[i] + t * dx[i]
        return p - jnp.clip(p, -hx[i], hx[i])

    lo, hi = zero, one
    for t in knots:
        down = sum(excess(t, i) * dx[i] for i in range(3)) <= 0.0  # f'(t) / 2 <= 0
        lo = jnp.where(down, jnp.maximum(lo, t), lo)
        hi = jnp.where(down, hi, jnp.minimum(hi, t))
    hi = jnp.maximum(hi, lo)
    # Between lo and hi each coordinate stays beyond +h, beyond -h or between: its excess
    # is a - sign h + t d (or 0), the squared distance a quadratic in t.
    num, den = zero, zero
    for i in range(3):
        mid = ax[i] + 0.5 * (lo + hi) * dx[i]
        sign = jnp.where(mid > hx[i], 1.0, jnp.where(mid < -hx[i], -1.0, 0.0))
        on = sign != 0.0
        num = num + jnp.where(on, (ax[i] - sign * hx[i]) * dx[i], 0.0)
        den = den + jnp.where(on, dx[i] * dx[i], 0.0)
    t = jax.lax.stop_gradient(jnp.clip(_ratio(-num, den), lo, hi))
    sq = sum(excess(t, i) ** 2 for i in range(3))
    pos = sq > 0.0
    apart = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    if not inside:
        return apart
    # Inside: max_i |p_i(t)| - h_i is the upper envelope of six lines, per axis one rising
    # (s_i p_i - h_i, s_i the sign of d_i) and one falling. By Helly's theorem on the line,
    # the least value over [0, 1] of a maximum of convex functions is the greatest over
    # pairs of the least value of the pair's maximum, and only a rising line against a
    # falling one (least where they cross, clamped) or a single line (at an end) can
    # bind: 9 crossings, no search. The crossing moves with the segment, and so does the
    # derivative (not held fixed: no envelope theorem at a kink).
    slope = [jnp.abs(dx[i]) for i in range(3)]
    rise0 = [jnp.where(dx[i] >= 0.0, ax[i], -ax[i]) - hx[i] for i in range(3)]
    fall0 = [jnp.where(dx[i] >= 0.0, -ax[i], ax[i]) - hx[i] for i in range(3)]
    depth = functools.reduce(
        jnp.maximum, [*rise0, *(f - k for f, k in zip(fall0, slope, strict=True))]
    )
    for i in range(3):
        for j in range(3):
            t = jnp.clip(_ratio(fall0[j] - rise0[i], slope[i] + slope[j]), 0.0, 1.0)
            pair = jnp.maximum(rise0[i] + slope[i] * t, fall0[j] - slope[j] * t)
            depth = jnp.maximum(depth, pair)
    return jnp.where(depth < 0.0, depth, apart)


def cylinder_sd(p: Array, length: Array | float, radius: Array | float) -> Array:
    """Signed distance of solid cylinders of axis z from 0 to ``length``."""
    radial = norm(p[:2]) - radius
    axial = jnp.abs(p[2] - 0.5 * length) - 0.5 * length
    q = jnp.stack([radial, axial])
    return norm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q, axis=0), 0.0)


def point_triangles(p: Array, tris: np.ndarray) -> Array:
    """Least distance from points p (3, ...) to the triangles ``tris`` (F, 3, 3): to the
    plane where the foot of the perpendicular falls inside the triangle, else to the
    nearest edge. All triangles at once (a triangle axis after the coordinates), which
    keeps the program small inside a golden-section loop."""
    extra = (1,) * (p.ndim - 1)
    x = p[:, None]  # (3, 1, ...)

    def corner(k: int) -> Array:
        return jnp.asarray(tris[:, k].T).reshape((3, len(tris), *extra))

    a, b, c = corner(0), corner(1), corner(2)
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    unit = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    n = jnp.asarray(unit.T).reshape((3, len(tris), *extra))
    height = dot(x - a, n)
    foot = x - height * n
    inside = jnp.ones_like(height, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside = inside & (dot(jnp.cross(v - u, foot - u, axis=0), n) >= 0.0)
    edges = jnp.minimum(
        jnp.minimum(point_segment(x, a, b), point_segment(x, b, c)), point_segment(x, c, a)
    )
    return jnp.min(jnp.where(inside, jnp.abs(height), edges), axis=0)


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
    offset ``delta`` (3, ...), B's centre minus A's): positive when apart (a lower bound of
    the distance), minus the penetration depth when overlapping.

    In A's frame (Gottschalk's OBB test): with C = ra^T rb and t = ra^T delta, axis A_i
    separates by |t_i| - ha_i - sum_j hb_j |C_ij|, axis B_j likewise, and axis A_i x B_j
    by the same with the cross product's projections, divided by its length
    sqrt(1 - C_ij^2) (a degenerate one, parallel edges, separates nothing the faces miss).
    """
    # Products and sums, not einsums (see cablecap._shape_distance.to_link).
    c = jnp.sum(ra[:, :, None] * rb[:, None, :], axis=0)
    ac = jnp.abs(c)
    t = jnp.sum(ra * delta[:, None], axis=0)
    seps = []
    for i in range(3):
        seps.append(jnp.abs(t[i]) - ha[i] - sum(hb[j] * ac[i, j] for j in range(3)))
    for j in range(3):
        tb = sum(c[i, j] * t[i] for i in range(3))
        seps.append(jnp.abs(tb) - hb[j] - sum(ha[i] * ac[i, j] for i in range(3)))
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            proj = jnp.abs(t[i2] * c[i1, j] - t[i1] * c[i2, j])
            reach = (
                ha[i1] * ac[i2, j] + ha[i2] * ac[i1, j] + hb[j1] * ac[i, j2] + hb[j2] * ac[i, j1]
            )
            sq = 1.0 - c[i, j] * c[i, j]
            ok = sq > 1e-12
            seps.append(jnp.where(ok, (proj - reach) / jnp.sqrt(jnp.where(ok, sq, 1.0)), -jnp.inf))
    out = seps[0]
    for x in seps[1:]:
        out = jnp.maximum(out, x)
    return out
