"""The unchecked kernels other modules call inside their own ``jit``: margins by a scan over
subsets, facet directions (fast where trusted), facets and signed distances."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from cablecap import _soa as soa

from ._directions import Directions, FacetArrays, directions_kernel, pow2_factor, support_kernel
from ._householder import fast_directions, householder_qr, q_times
from ._zonotope import DEFAULT_RTOL, generator_subsets

#: Subsets per step of :func:`scan_margins`.
SCAN_SUBSETS = 64


def scan_margins(x: soa.Mat, c0: soa.Vec, g: soa.Mat, rtol: float | Array) -> tuple[Array, Array]:
    """For ``m > d + 1`` generators: the signed distance of the origin to the zonotope
    ``c0 + sum_i [0, x_i]`` (min over its facets ``+-n`` of ``h(+-n)``) and the margin
    ``min_{+-n} sum_i max(0, +-n.g_i)`` of the origin in ``{G f : 0 <= f <= 1}`` (``g``
    spans the same directions as ``x``), batch last, over every (d-1)-subset of the
    generators in a ``fori_loop`` of :data:`SCAN_SUBSETS` subsets a step: memory and
    compile time stay flat however many subsets there are (C(18, 8) = 43,758 for a
    9-DoF robot with 18 cables).

    A subset's unit normal is the last column of Q in a Householder QR of its unit columns
    (orthogonal to all of them), and the generalized cross product's length is
    ``|det R|``, the (d-1)-volume of the subset: valid when above ``rtol``, as in
    :func:`cross_normals`. Both margins are ``inf`` where no subset is valid.
    """
    d, m = len(x), len(x[0])
    like = next(e for row in x for e in row if not isinstance(e, float))
    ex = jnp.stack([soa.stack(row, like) for row in x])  # (d, m, B)
    gs = jnp.stack([soa.stack(row, like) for row in g])
    centre = soa.stack(c0, like)  # (d, B)
    # Unit columns from a copy scaled by a power of two (see pow2_factor): no underflow.
    ex_s = ex * pow2_factor(jnp.max(jnp.abs(ex), axis=(0, 1)))
    size = jnp.sqrt(functools.reduce(jnp.add, [ex_s[a] ** 2 for a in range(d)]))  # (m, B)
    unit = ex_s / jnp.where(size > 0, size, 1.0)
    subsets = generator_subsets(m, d - 1)
    per_step = min(SCAN_SUBSETS, len(subsets))
    steps = -(-len(subsets) // per_step)
    # Padded with repeats of the last subset: a repeated facet changes no minimum.
    pad = np.repeat(subsets[-1:], steps * per_step - len(subsets), axis=0)
    table = jnp.asarray(np.concatenate([subsets, pad]).reshape(steps, per_step, d - 1))
    last = [1.0 if a == d - 1 else 0.0 for a in range(d)]

    def step(k: Array, best: tuple[Array, Array]) -> tuple[Array, Array]:
        picked = jnp.take(unit, table[k], axis=1)  # (d, K, d-1, B)
        r_mat, reflectors = householder_qr(
            [[picked[a, :, c] for c in range(d - 1)] for a in range(d)]
        )
        normal = q_times(reflectors, last)  # d entries (K, B), orthogonal to the subset
        volume = jnp.abs(functools.reduce(jnp.multiply, [r_mat[c][c] for c in range(d - 1)]))
        valid = volume > rtol
        on_x = [soa.dot(normal, [ex[a, i][None] for a in range(d)]) for i in range(m)]
        on_g = [soa.dot(normal, [gs[a, i][None] for a in range(d)]) for i in range(m)]
        level = soa.dot(normal, [centre[a][None] for a in range(d)])
        along = soa.add(level, soa.total([jnp.maximum(t, 0.0) for t in on_x]))
        against = soa.sub(soa.total([jnp.maximum(-t, 0.0) for t in on_x]), level)
        gain = soa.total([jnp.maximum(t, 0.0) for t in on_g])
        loss = soa.total([jnp.maximum(-t, 0.0) for t in on_g])
        dist = jnp.min(jnp.where(valid, jnp.minimum(along, against), jnp.inf), axis=0)
        spread = jnp.min(jnp.where(valid, jnp.minimum(gain, loss), jnp.inf), axis=0)
        return jnp.minimum(best[0], dist), jnp.minimum(best[1], spread)

    inf = jnp.full(like.shape, jnp.inf, like.dtype)
    return jax.lax.fori_loop(0, steps, step, (inf, inf))


_directions_jit = jax.jit(directions_kernel)
_fast_jit = jax.jit(fast_directions)

#: Poses per call of the general kernel on the sets the fast one does not trust: a fixed
#: compiled size, so that a set's result never depends on which others share its call.
FALLBACK_BATCH = 64

#: Facet subsets per call of the general kernel: sets with many subsets are taken fewer at
#: a time (BioBiped's C(18, 8) = 43,758 subsets: 4 poses a call, 0.2 s instead of 3 s for
#: a full call of 64 when a single pose is untrusted).
FALLBACK_SUBSETS = 2**18


def fallback_batch(d: int, m: int) -> int:
    """Poses per call of the general kernel for sets of ``m`` generators in R^d: the
    largest power of two up to :data:`FALLBACK_BATCH` whose calls visit at most
    :data:`FALLBACK_SUBSETS` subsets; fixed per (d, m), so still independent of which
    sets share a call."""
    subsets = math.comb(m, d - 1) if 1 <= d <= m + 1 else 1
    size = FALLBACK_BATCH
    while size > 1 and size * subsets > FALLBACK_SUBSETS:
        size //= 2
    return size


def facet_directions(extents: Array, rtol: float = DEFAULT_RTOL) -> Directions:
    """:func:`directions_kernel` of a batch, fast: the Householder kernel where it is trusted, the
    general one (with an SVD) for the rest (flat, ill-conditioned or non-finite sets).

    Batch-first and not traceable (it decides in Python which sets need the general
    kernel); inside ``jit``/``vmap`` use :func:`directions_kernel`.

    Parameters
    ----------
    extents : Array, shape (..., d, m)
    rtol : float
    """
    d, m = extents.shape[-2:]
    batch = extents.shape[:-2]
    flat = jnp.reshape(jnp.asarray(extents), (-1, d, m))
    if d < 2 or m < d or flat.shape[0] == 0:
        out = _directions_jit(flat, rtol)
    else:
        out, trusted = _fast_jit(flat, rtol)
        rest = np.flatnonzero(~np.asarray(trusted))
        size = fallback_batch(d, m)
        for start in range(0, rest.size, size):
            index = rest[start : start + size]
            padded = np.resize(index, size)  # repeats: same results, written twice
            general = _directions_jit(flat[padded], rtol)
            out = Directions(
                *(o.at[index].set(g[: index.size]) for o, g in zip(out, general, strict=True))
            )
    return Directions(*(jnp.reshape(o, (*batch, *o.shape[1:])) for o in out))


#: A null-projector column shorter than this (squared) is rounding noise, not a direction:
#: its normalized direction would be off by eps / sqrt(P_ii), here at most ~1e-12.
NULL_COLUMN_MIN = 1e-8


def canonical_null(null: Array, midpoint: Array) -> tuple[Array, Array]:
    """Basis-free null rows ``(..., d, d)`` and their validity from an orthonormal null basis
    (rows, zero where not valid) and the set's midpoint ``(..., d)``: row i is the
    projector's column P e_i / |P e_i|, except that the longest column gives way to
    P midpoint / |P midpoint| (where that is not zero). With one null direction n every row
    is +-n, as before; with more, nothing depends on which basis the SVD returned."""
    proj = jnp.einsum("...kd,...ke->...de", null, null)
    diag = jnp.diagonal(proj, axis1=-2, axis2=-1)
    valid = diag > NULL_COLUMN_MIN
    rows = proj / jnp.sqrt(jnp.where(valid, diag, 1.0))[..., None]
    aim = jnp.einsum("...de,...e->...d", proj, midpoint)
    size = jnp.linalg.norm(aim, axis=-1, keepdims=True)
    longest = jnp.arange(diag.shape[-1]) == jnp.argmax(diag, axis=-1, keepdims=True)
    swap = (longest & valid & (size > 0))[..., None]
    rows = jnp.where(swap, (aim / jnp.where(size > 0, size, 1.0))[..., None, :], rows)
    return jnp.where(valid[..., None], rows, 0.0), valid


def facets_kernel(
    generators: Array,
    lower: Array,
    upper: Array,
    center: Array,
    *,
    rtol: float | Array = DEFAULT_RTOL,
    directions: Directions | None = None,
) -> FacetArrays:
    """H-representation of zonotopes by hyperplane shifting; see :class:`Facets`.

    Parameters
    ----------
    generators : Array, shape (..., d, m)
    lower, upper : Array, shape (..., m)
        ``lower <= upper`` (not checked here).
    center : Array, shape (..., d)
    rtol : float
        See :data:`DEFAULT_RTOL`.
    directions : Directions, optional
        :func:`facet_directions` (or :func:`directions_kernel`) of the extents
        ``generators * (upper - lower)``, if already computed.

    Returns
    -------
    normals : Array, shape (..., F, d)
    offsets : Array, shape (..., F)
    valid : Array of bool, shape (..., F)
        ``F = 2 C(m, d-1) + 2 d``; the row layout is described in :class:`Facets`.
    """
    if directions is None:
        # The set only sees g_i (upper_i - lower_i): a generator with a zero range spans
        # nothing, and the subsets containing it would give supporting planes, not facets.
        directions = directions_kernel(generators * (upper - lower)[..., None, :], rtol)
    cross, cross_valid, null, null_valid = directions
    both = jnp.concatenate([cross, -cross], axis=-2)
    shifted = support_kernel(generators, lower, upper, center, both)
    # Along a null direction the set's width is rounding noise by definition; dropping it and
    # using the exact midpoint for both signs makes the distance of a flat set exactly
    # -|n.(p - midpoint)| <= 0, rather than a few ulps above zero on the set.
    midpoint = center + jnp.einsum("...dm,...m->...d", generators, (lower + upper) / 2)
    null, null_valid = canonical_null(null, midpoint)
    level = jnp.einsum("...kd,...d->...k", null, midpoint)
    # The centre may carry batch axes that the generators and bounds lack.
    batch = jnp.broadcast_shapes(shifted.shape[:-1], level.shape[:-1])
    d = null.shape[-1]

    def wide(x: Array, *tail: int) -> Array:
        return jnp.broadcast_to(x, (*batch, *tail))

    f = both.shape[-2]
    offsets = jnp.concatenate([wide(shifted, f), wide(level, d), -wide(level, d)], -1)
    normals = jnp.concatenate([wide(both, f, d), wide(null, d, d), -wide(null, d, d)], -2)
    flags = [wide(cross_valid, f // 2)] * 2 + [wide(null_valid, d)] * 2
    return FacetArrays(normals, offsets, jnp.concatenate(flags, axis=-1))


def signed_distance_kernel(normals: Array, offsets: Array, valid: Array, points: Array) -> Array:
    """Minimum facet slack ``min_n (h(n) - n.p)`` over valid facets; positive inside.

    Parameters
    ----------
    normals : Array, shape (..., F, d)
    offsets : Array, shape (..., F)
    valid : Array of bool, shape (..., F)
    points : Array, shape (..., P, d)

    Returns
    -------
    Array, shape (..., P)
        ``+inf`` only if no facet is valid, which :func:`facets_kernel` never returns.
    """
    slack = offsets[..., None, :] - jnp.einsum("...pd,...fd->...pf", points, normals)
    return jnp.min(jnp.where(valid[..., None, :], slack, jnp.inf), axis=-1)
