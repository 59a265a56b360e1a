"""Batch-first facet directions: the generalized cross products of (d-1)-subsets of the
generators, with the null directions of flat sets from an SVD."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from cablecap._minors import maximal_minors


def support_kernel(
    generators: Array, lower: Array, upper: Array, center: Array, directions: Array
) -> Array:
    """Support function ``h(n) = n.c + sum_i max(n.g_i lower_i, n.g_i upper_i)``.

    Parameters
    ----------
    generators : Array, shape (..., d, m)
    lower, upper : Array, shape (..., m)
    center : Array, shape (..., d)
    directions : Array, shape (..., K, d)
        Need not be unit vectors; ``h`` is positively homogeneous.

    Returns
    -------
    Array, shape (..., K)
    """
    reach = jnp.einsum("...kd,...dm->...km", directions, generators)
    extreme = jnp.maximum(reach * lower[..., None, :], reach * upper[..., None, :])
    return jnp.einsum("...kd,...d->...k", directions, center) + extreme.sum(axis=-1)


def lead_sum(x: Array) -> Array:
    """``x.sum(axis=0)`` as a chain of adds: XLA on CPU runs reductions across the leading
    axis of batch-last arrays far slower than elementwise chains (measured ~30x)."""
    return functools.reduce(jnp.add, [x[i] for i in range(x.shape[0])])


def pow2_factor(largest: Array) -> Array:
    """``2^-e`` with ``2^(e-1) <= largest < 2^e`` (1 where ``largest`` is 0 or not finite):
    multiplying by it is exact, and brings the largest entry into [0.5, 1), so sums of
    squares neither underflow (generators of 1e-258) nor overflow (1e250). Directions are
    invariant to it bit for bit (a power of two only shifts exponents)."""
    _, e = jnp.frexp(jnp.where(jnp.isfinite(largest) & (largest > 0), largest, 1.0))
    return jnp.ldexp(jnp.ones_like(largest), -jnp.clip(e, -1000, 1000))


def normalized(extents: Array) -> Array:
    """``extents (..., d, m)`` times :func:`pow2_factor` of each set's largest entry."""
    largest = jnp.max(jnp.abs(extents), axis=(-2, -1), initial=0.0)
    return extents * pow2_factor(largest)[..., None, None]


def unit_rows(components: Array, rtol: float | Array) -> tuple[Array, Array]:
    """Vectors with their components on the leading axis, ``(d, ...)``, scaled to unit
    length where longer than ``rtol`` and zero elsewhere; also which were, ``(...)``."""
    size = jnp.sqrt(lead_sum(components**2))
    valid = size > rtol
    unit = components / jnp.where(valid, size, 1.0)
    return jnp.where(valid, unit, 0.0), valid


def cross_normals(extents: Array, rtol: float | Array) -> tuple[Array, Array]:
    """Unit normals of the hyperplanes spanned by every (d-1)-subset of generators, from all
    (d-1) x (d-1) minors of the generators scaled to unit length.

    Unit columns make the cross product's length the sine-volume of the subset, in [0, 1],
    so one relative threshold serves every scale; zero columns stay zero and so make every
    subset containing them degenerate. Batch-first and without the SVD of
    :func:`directions_kernel`, so differentiable: :mod:`cablecap.design` optimises sets
    that are not flat with it.

    ``extents (..., d, m)`` and a relative threshold ``rtol`` give ``normals (..., C, d)``
    (zero where the subset is degenerate; subsets in ``itertools.combinations`` order) and
    ``valid (..., C)``.
    """
    d, m = extents.shape[-2:]
    batch = extents.shape[:-2]
    if d == 1:
        # The only subset is empty and the determinant of a 0x0 matrix is 1: the "hyperplane"
        # is the origin of the line, with normal +1 (and -1 from the caller).
        return jnp.ones((*batch, 1, 1)), jnp.ones((*batch, 1), dtype=bool)
    lengths = jnp.linalg.norm(extents, axis=-2, keepdims=True)
    minors = maximal_minors(extents / jnp.where(lengths > 0, lengths, 1.0), d - 1)
    # Generalized cross product: component k is (-1)^k times the minor leaving out row k
    # (row r of the minors leaves out row d-1-r).
    signs = jnp.where(jnp.arange(d) % 2 == 0, 1.0, -1.0)[:, None]
    normals, valid = unit_rows(jnp.moveaxis(signs * minors[..., ::-1, :], -2, 0), rtol)
    return jnp.moveaxis(normals, 0, -1), valid


def null_directions(extents: Array, rtol: float | Array) -> tuple[Array, Array]:
    """Left-singular directions of the generators and which of them are null.

    Parameters
    ----------
    extents : Array, shape (..., d, m)
    rtol : float

    Returns
    -------
    directions : Array, shape (..., d, d)
        Row ``k`` is the k-th left-singular vector (``full_matrices`` so ``m < d`` works).
    null : Array of bool, shape (..., d)
        Singular value at most ``rtol`` times the largest; all-zero generators make every
        direction null (``0 <= 0``) without dividing by zero.
    """
    d, m = extents.shape[-2:]
    left, singular, _ = jnp.linalg.svd(extents, full_matrices=True)
    padding = jnp.zeros((*singular.shape[:-1], d - min(d, m)))
    singular = jnp.concatenate([singular, padding], axis=-1)
    largest = singular.max(axis=-1, keepdims=True, initial=0.0)
    return jnp.swapaxes(left, -1, -2), singular <= rtol * largest


class Directions(NamedTuple):
    """Facet directions of a batch of zonotopes (jnp arrays); see :class:`Facets`.

    Attributes
    ----------
    cross : Array, shape (..., C, d) — cross-product normals, zero where not valid.
    cross_valid : Array of bool, shape (..., C)
    null : Array, shape (..., d, d) — null directions, zero unless valid.
    null_valid : Array of bool, shape (..., d)
    """

    cross: Array
    cross_valid: Array
    null: Array
    null_valid: Array


class FacetArrays(NamedTuple):
    """:class:`Facets` as jnp arrays, the output of :func:`facets_kernel`."""

    normals: Array
    offsets: Array
    valid: Array


def directions_kernel(extents: Array, rtol: float | Array) -> Directions:
    """Facet directions of any zonotope: all minors for the normals, an SVD for flatness.

    Parameters
    ----------
    extents : Array, shape (..., d, m) — generators times their ranges.
    rtol : float
    """
    extents = normalized(extents)  # directions do not depend on the scale: remove it
    cross, cross_valid = cross_normals(extents, rtol)
    null, null_valid = null_directions(extents, rtol)
    # A set where no (d-1)-subset spans a hyperplane is at most (d-2)-dimensional, even when
    # its two weakest singular values sit just above the threshold (thin in two directions):
    # call those null so that some facet always remains and the distance stays finite.
    d = extents.shape[-2]
    hollow = ~cross_valid.any(axis=-1, keepdims=True)
    null_valid = null_valid | (hollow & (jnp.arange(d) >= d - 2))
    return Directions(cross, cross_valid, jnp.where(null_valid[..., None], null, 0.0), null_valid)


#: :func:`householder_facets` is trusted where ``min_i |x_i| / (|R^-1|_F |X|_F)``, a lower
#: bound on ``sigma_min / sigma_max`` of the extents ``X`` (R: the triangular factor of the
#: unit columns), exceeds this many times ``rtol``: the set is then certainly not flat and
#: the normals carry a relative error of at most ~1e-12.
TRUST_MARGIN = 1e4
