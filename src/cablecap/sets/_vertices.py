"""Vertices of a zonotope of dimension up to 3, for plotting: polygons by sorting edges,
polyhedra from the facets."""

from __future__ import annotations

from typing import Any

import numpy as np

from cablecap._errors import InputError
from cablecap._jax import float64

from ._checked import checked_zonotope
from ._zonotope import DEFAULT_RTOL, generator_subsets


@float64
def vertices(
    generators: Any, lower: Any, upper: Any, center: Any = None, *, rtol: float = DEFAULT_RTOL
) -> np.ndarray:
    """Vertices of one zonotope of dimension ``d <= 3``, for plotting.

    Parameters
    ----------
    generators : array, shape (d, m)
    lower, upper : array, shape (m,)
    center : array, shape (d,), optional
    rtol : float
        Degeneracy threshold, see :data:`DEFAULT_RTOL`.

    Returns
    -------
    ndarray, shape (k, d)
        ``d = 1``: the two end points, low then high. ``d = 2``: the polygon's vertices in
        counter-clockwise order. ``d = 3``: the vertices, sorted lexicographically. A flat set
        is handled in its affine hull (a polygon in space, a segment, a single point), so it
        may have fewer vertices.

    Raises
    ------
    InputError
        On batch axes, ``d > 3`` or the errors of :func:`facets`.
    """
    gens, low, high, mid, batch = checked_zonotope(generators, lower, upper, center)
    if batch or gens.ndim != 2 or low.ndim != 1 or high.ndim != 1 or mid.ndim != 1:
        raise InputError("vertices() takes a single zonotope, without batch axes")
    d = gens.shape[0]
    if d > 3:
        raise InputError(f"vertices() supports d <= 3, got d = {d}")
    base = mid + gens @ low
    extents = gens * (high - low)
    # Work in an orthonormal basis of the affine hull so that flat sets reduce to the
    # lower-dimensional construction; keep the identity when full so d = 2 stays CCW.
    left, singular, _ = np.linalg.svd(extents, full_matrices=True)
    rank = int(np.sum(singular > rtol * np.max(singular, initial=0.0)))
    basis = np.eye(d) if rank == d else left[:, :rank]
    reduced = basis.T @ extents
    if rank == 0:
        local = np.zeros((1, 0))
    elif rank == 1:
        local = np.array([[np.minimum(reduced, 0).sum()], [np.maximum(reduced, 0).sum()]])
    elif rank == 2:
        local = _polygon(reduced.T, rtol)
    else:
        local = _polyhedron_vertices(reduced, rtol)
    return base + local @ basis.T


def _polygon(edges: np.ndarray, rtol: float) -> np.ndarray:
    """Counter-clockwise vertices of the 2-D zonotope ``sum_i [0, e_i]``, shape (k, 2).

    Parameters
    ----------
    edges : ndarray, shape (m, 2)
    """
    lengths = np.linalg.norm(edges, axis=1)
    edges = edges[lengths > rtol * np.max(lengths, initial=0.0)]
    if not len(edges):
        return np.zeros((1, 2))
    # Turn every edge into the upper half-plane, angles in [0, pi): [0, e] = e + [0, -e], so a
    # flipped edge moves the start. The start is then the bottom-left vertex and walking the
    # edges by increasing angle, then their negatives, goes once around counter-clockwise.
    down = (edges[:, 1] < 0) | ((edges[:, 1] == 0) & (edges[:, 0] < 0))
    start = edges[down].sum(axis=0)
    edges = np.where(down[:, None], -edges, edges)
    edges = edges[np.argsort(np.arctan2(edges[:, 1], edges[:, 0]))]
    # Parallel generators add up to one edge; kept apart they would put vertices mid-edge.
    merged = [edges[0]]
    for edge in edges[1:]:
        last = merged[-1]
        area = last[0] * edge[1] - last[1] * edge[0]
        if abs(area) <= rtol * np.linalg.norm(last) * np.linalg.norm(edge):
            merged[-1] = last + edge
        else:
            merged.append(edge)
    walk = np.concatenate([merged, -np.asarray(merged)])
    return start + np.concatenate([np.zeros((1, 2)), np.cumsum(walk, axis=0)[:-1]])


def _polyhedron_vertices(extents: np.ndarray, rtol: float) -> np.ndarray:
    """Vertices of the full-dimensional 3-D zonotope ``sum_i [0, w_i]``, shape (k, 3).

    Each facet (normal ``n`` from a pair of generators) is itself the 2-D zonotope of the
    generators in its plane, shifted by the generators that ``n`` sees positively; the
    vertices of ``Z`` are those of its facets.

    Parameters
    ----------
    extents : ndarray, shape (3, m)
    """
    lengths = np.linalg.norm(extents, axis=0)
    extents = extents[:, lengths > 0]
    unit = extents / np.linalg.norm(extents, axis=0)
    found = []
    for i, j in generator_subsets(unit.shape[1], 2):
        normal = np.cross(unit[:, i], unit[:, j])
        size = np.linalg.norm(normal)
        if size <= rtol:
            continue
        normal /= size
        plane = np.stack([unit[:, i], np.cross(normal, unit[:, i])])  # (2, 3), orthonormal
        reach = normal @ unit
        inplane = np.abs(reach) <= rtol
        polygon = _polygon((plane @ extents[:, inplane]).T, rtol) @ plane
        for sign in (1.0, -1.0):
            seen = ~inplane & (sign * reach > 0)
            found.append(extents[:, seen].sum(axis=1) + polygon)
    points = np.concatenate(found)
    apart = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)
    repeat = np.triu(apart <= rtol * lengths.sum(), k=1).any(axis=0)
    points = points[~repeat]
    return points[np.lexsort(points.T[::-1])]
