"""Signed distances of the model's shapes (:mod:`cablecap.shapes`), in their frames: a
shape at points and over segments, and a link's shape against an obstacle, batch last,
for :mod:`cablecap.interference` (the closed forms and searches are in
:mod:`cablecap._distance`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import _distance as g
from .shapes import Box, Capsule, ConvexMesh, Cylinder, HalfSpace, Shape, Sphere

Array = jax.Array


def col(v: object, ndim: int) -> Array:
    """A constant 3-vector (or 3x3 matrix) shaped to broadcast against (3, ...) arrays."""
    arr = jnp.asarray(np.asarray(v, dtype=float))
    return arr.reshape(arr.shape + (1,) * (ndim - 1))


def axis_frame(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[np.ndarray, float]:
    """A rotation whose third column is the unit axis a->b, and the axis' length."""
    u = np.subtract(b, a)
    length = float(np.linalg.norm(u))
    u = u / length
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(u, e1), u]), length


def local(rot: np.ndarray, origin: object, x: Array) -> Array:
    """Points x (3, ...) in the frame of constant rotation ``rot`` and ``origin``."""
    diff = x - col(origin, x.ndim)
    if np.allclose(rot, np.eye(3), rtol=0.0, atol=0.0):  # most shapes: no product at all
        return diff
    # Products and a sum, not an einsum (see to_link).
    return jnp.sum(col(rot, x.ndim) * diff[:, None], axis=0)


def point_sd(shape: Shape, p: Array) -> Array:
    """The shape's signed distance at points p (3, ...), in the shape's frame."""
    n = p.ndim
    if isinstance(shape, Sphere):
        return g.norm(p - col(shape.center, n)) - shape.radius
    if isinstance(shape, Capsule):
        return g.point_segment(p, col(shape.a, n), col(shape.b, n)) - shape.radius
    if isinstance(shape, HalfSpace):
        unit = np.asarray(shape.normal) / np.linalg.norm(shape.normal)
        return g.dot(p - col(shape.point, n), col(unit, n))
    if isinstance(shape, Cylinder):
        rot, length = axis_frame(shape.a, shape.b)
        return g.cylinder_sd(local(rot, shape.a, p), length, shape.radius)
    if isinstance(shape, Box):
        h = col(np.asarray(shape.size) / 2, n)
        return g.box_sd(local(shape.matrix, shape.center, p), h)
    tris = shape.triangles
    normals, offsets = shape.planes
    return g.mesh_sd(p, tris, normals, offsets)


def segment_sd(shape: Shape, a: Array, b: Array) -> Array:
    """The least signed distance of the shape over the segments a-b (3, ...)."""
    n = a.ndim
    if isinstance(shape, Sphere):
        return g.point_segment(col(shape.center, n), a, b) - shape.radius
    if isinstance(shape, Capsule):
        return g.segment_segment(a, b, col(shape.a, n), col(shape.b, n)) - shape.radius
    if isinstance(shape, HalfSpace):
        return jnp.minimum(point_sd(shape, a), point_sd(shape, b))
    if isinstance(shape, Box):
        h = col(np.asarray(shape.size) / 2, n)
        la, lb = (local(shape.matrix, shape.center, x) for x in (a, b))
        return g.segment_box(la, lb, h)
    return g.golden_min(functools.partial(point_sd, shape), a, b)


def to_link(rot: Array, origin: Array, x: Array) -> Array:
    """World points x (3, n, B) in a link frame (rot (3, 3, B), origin (3, B)).

    Written out on materialized inputs, not an einsum: XLA's CPU backend runs a dot with a
    trailing batch axis as thousands of 3x3 products, and its fusion recomputes a fused
    producer for each slice taken of it (see :func:`cablecap._distance.segment_box`)."""
    diff, rot = jax.lax.optimization_barrier((x - origin[:, None], rot))
    return jnp.stack([sum(rot[j, i][None] * diff[j] for j in range(3)) for i in range(3)])


def to_world(rot: Array, origin: Array, x: Array) -> Array:
    """Link-frame points x (3, n, B) or constants (3, n, 1) in the world frame."""
    return jnp.sum(rot[:, :, None, :] * x[None], axis=1) + origin[:, None]


def shape_obstacle(shape: Shape, rot: Array, origin: Array, ob: Shape) -> Array:
    """Signed clearance (B,) of a link shape (link frame rot, origin) and an obstacle."""
    B = origin.shape[-1]

    def world(v: object) -> Array:
        return to_world(rot, origin, col(v, 3).reshape(3, 1, 1) + jnp.zeros((3, 1, B)))[:, 0]

    if isinstance(ob, HalfSpace):  # the shape's deepest point along -normal, exactly
        unit = col(np.asarray(ob.normal) / np.linalg.norm(ob.normal), 2)
        height = functools.partial(lambda u, x: g.dot(x - col(ob.point, 2), u), unit)
        if isinstance(shape, Sphere):
            return height(world(shape.center)) - shape.radius
        if isinstance(shape, Capsule):
            return jnp.minimum(height(world(shape.a)), height(world(shape.b))) - shape.radius
        if isinstance(shape, Cylinder):
            wa, wb = world(shape.a), world(shape.b)
            u = (wb - wa) / float(np.linalg.norm(np.subtract(shape.b, shape.a)))
            across = g.norm(unit - g.dot(unit, u) * u)
            return jnp.minimum(height(wa), height(wb)) - shape.radius * across
        if isinstance(shape, Box):
            axes = jnp.sum(rot[:, :, None, :] * jnp.asarray(shape.matrix)[None, :, :, None], axis=1)
            reach = sum(shape.size[i] / 2 * jnp.abs(g.dot(unit, axes[:, i])) for i in range(3))
            return height(world(shape.center)) - reach
        assert isinstance(shape, ConvexMesh)
        verts = to_world(rot, origin, jnp.asarray(np.asarray(shape.vertices).T)[:, :, None])
        return jnp.min(g.dot(verts - col(ob.point, 3), unit[:, None]), axis=0)
    if isinstance(shape, Sphere):
        return point_sd(ob, world(shape.center)) - shape.radius
    if isinstance(shape, Capsule):
        return segment_sd(ob, world(shape.a), world(shape.b)) - shape.radius
    if isinstance(ob, Sphere | Capsule):  # the obstacle's core in the link frame
        core = (ob.center,) if isinstance(ob, Sphere) else (ob.a, ob.b)
        ends = [to_link(rot, origin, col(c, 3) + jnp.zeros((3, 1, B)))[:, 0] for c in core]
        got = point_sd(shape, ends[0]) if len(ends) == 1 else segment_sd(shape, *ends)
        return got - ob.radius
    assert isinstance(shape, Box | ConvexMesh) and isinstance(ob, Box | ConvexMesh)
    if isinstance(shape, Box) and isinstance(ob, Box):
        return box_box(shape, rot, origin, ob)
    return polytopes(shape, rot, origin, ob)


def polytope(shape: Box | ConvexMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box's or a mesh's vertices (n, 3), edges as vertex index pairs (k, 2) and face
    normals (f, 3), in the frame the shape is given in."""
    if isinstance(shape, Box):
        h = np.asarray(shape.size) / 2
        verts = np.asarray(shape.center) + g.box_corners(h) @ shape.matrix.T
        return verts, g.BOX_EDGES, shape.matrix.T
    verts = np.asarray(shape.vertices)
    index = {tuple(v): k for k, v in enumerate(shape.vertices)}
    edges = set()
    for tri in shape.triangles:
        ids = [index[tuple(float(x) for x in v)] for v in tri]
        edges |= {tuple(sorted((ids[k], ids[(k + 1) % 3]))) for k in range(3)}
    return verts, np.array(sorted(edges)), shape.planes[0]


def polytopes(shape: Box | ConvexMesh, rot: Array, origin: Array, ob: Box | ConvexMesh) -> Array:
    """Signed clearance (B,) of a convex polytope on a link and a polytope obstacle (a
    mesh among them). Apart, a closest pair can be taken on an edge of the first or at a
    vertex of the second (as for two boxes); overlapping, the separating axis theorem
    over both shapes' face normals and the cross products of their edge directions gives
    the penetration depth exactly."""
    B = origin.shape[-1]
    va, ea, na = polytope(shape)
    vb, eb, nb = polytope(ob)
    world_a = to_world(rot, origin, jnp.asarray(va.T)[:, :, None] + jnp.zeros((3, 1, B)))
    i, j = ea[:, 0], ea[:, 1]
    edges = jnp.min(segment_sd(ob, world_a[:, i], world_a[:, j]), axis=0)
    vb_link = to_link(rot, origin, jnp.asarray(vb.T)[:, :, None] + jnp.zeros((3, 1, B)))
    corners = jnp.min(point_sd(shape, vb_link), axis=0)
    apart = jnp.minimum(edges, corners)
    # Candidate axes in the world frame: A's turn with the link, B's are constants.
    dirs_a = va[ea[:, 1]] - va[ea[:, 0]]
    dirs_b = vb[eb[:, 1]] - vb[eb[:, 0]]
    axes_a = jnp.sum(
        rot[:, :, None, :] * jnp.asarray(np.concatenate([na, dirs_a]).T)[None, :, :, None], axis=1
    )
    n_faces = len(na)
    faces_a, edge_a = axes_a[:, :n_faces], axes_a[:, n_faces:]
    const_b = jnp.asarray(nb.T)[:, :, None] + jnp.zeros((3, 1, B))
    crosses = jnp.cross(edge_a[:, :, None], jnp.asarray(dirs_b.T)[:, None, :, None], axis=0)
    axes = jnp.concatenate([faces_a, const_b, crosses.reshape(3, -1, B)], axis=1)
    length = g.norm(axes)
    ok = length > 1e-9 * jnp.max(length, axis=0)
    unit = axes / jnp.where(ok, length, 1.0)
    proj_a = jnp.einsum("knb,kvb->nvb", unit, world_a)
    proj_b = jnp.einsum("knb,vk->nvb", unit, jnp.asarray(vb))
    sep = jnp.maximum(
        jnp.min(proj_b, axis=1) - jnp.max(proj_a, axis=1),
        jnp.min(proj_a, axis=1) - jnp.max(proj_b, axis=1),
    )
    sat = jnp.max(jnp.where(ok, sep, -jnp.inf), axis=0)
    return jnp.where(sat > 0.0, apart, sat)


def box_box(box: Box, rot: Array, origin: Array, ob: Box) -> Array:
    """Signed clearance (B,) of a box on a link and a box obstacle: A's edges and B's
    corners against the other box apart, the 15 separating axes overlapping."""
    B = origin.shape[-1]
    ha, hb = np.asarray(box.size) / 2, np.asarray(ob.size) / 2
    ca = np.asarray(box.center)[:, None] + box.matrix @ g.box_corners(ha).T  # link frame
    corners_a = to_world(rot, origin, jnp.asarray(ca)[:, :, None] + jnp.zeros((3, 8, B)))
    in_b = local(ob.matrix, ob.center, corners_a)
    cb = jnp.asarray(np.asarray(ob.center)[:, None] + ob.matrix @ g.box_corners(hb).T)
    in_a = local(box.matrix, box.center, to_link(rot, origin, cb[:, :, None] + 0.0 * in_b))
    i, j = g.BOX_EDGES[:, 0], g.BOX_EDGES[:, 1]
    # Only read where the boxes are apart (sat > 0): the closest pair of two polytopes
    # can then be taken on an edge of A or at a vertex of B (face-vertex, edge-edge and
    # every degenerate case included), so A's 12 edges against B and B's 8 corners
    # against A give the distance exactly.
    edges = jnp.min(g.segment_box(in_b[:, i], in_b[:, j], col(hb, 3), inside=False), axis=0)
    corners = jnp.min(g.norm(in_a - jnp.clip(in_a, -col(ha, 3), col(ha, 3))), axis=0)
    apart = jnp.minimum(edges, corners)
    axes_a = jnp.sum(rot[:, :, None, :] * jnp.asarray(box.matrix)[None, :, :, None], axis=1)
    centre_a = to_world(rot, origin, col(box.center, 3) + jnp.zeros((3, 1, B)))[:, 0]
    delta = col(ob.center, 2) - centre_a
    axes_b = jnp.asarray(ob.matrix)[:, :, None] + jnp.zeros((3, 3, B))
    sat = g.sat_depth(axes_a, col(ha, 2), axes_b, col(hb, 2), delta)
    return jnp.where(sat > 0.0, apart, sat)
