"""Zonotopes: facets, signed distance, containment, support and vertices.

A zonotope here is ``Z = { c + G f : lower <= f <= upper }`` with generators ``G`` of shape
``(d, m)``, per-generator bounds and a centre offset ``c``. This module knows nothing about
robots: the available wrench and acceleration sets are built elsewhere and handed in.

The H-representation comes from the hyperplane-shifting construction. Every (d-1)-subset of
the generators spans a hyperplane; its normal ``n`` (the generalized cross product) is a facet
normal of ``Z``, both ``n`` and ``-n``, with offset ``h(n) = max_{z in Z} n.z``. This costs
``C(m, d-1)`` small determinants instead of the ``2^m`` corners and a convex hull; for
``m <= d + 1`` generators (e.g. a 6-DoF robot with 7 cables) one Householder QR gives
them all (:func:`householder_facets`).

Two layers. The analysis functions (:func:`facets`, :func:`signed_distance`, :func:`contains`,
...) are batch-first (every array may carry leading batch axes ``...`` that broadcast),
validate their input, run in JAX float64 and return numpy arrays. The kernels take and return
jnp arrays without checks, so that other modules (:mod:`cablecap.metrics`) call them inside
their own ``jit``: batch-first :func:`facets_kernel`, :func:`signed_distance_kernel`,
:func:`support_kernel`, :func:`directions_kernel`, and batch-last (:mod:`cablecap._soa`)
:func:`householder_facets` and :func:`scan_margins`.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from cablecap import _soa as soa
from cablecap._errors import InputError, SolverError
from cablecap._jax import float64
from cablecap._minors import maximal_minors

__all__ = [
    "DEFAULT_RTOL",
    "DEFAULT_TOL",
    "Directions",
    "FacetArrays",
    "FacetRows",
    "Facets",
    "contains",
    "cross_normals",
    "directions_kernel",
    "distance_to_zonotope",
    "facet_directions",
    "facets",
    "facets_kernel",
    "householder_facets",
    "scan_margins",
    "signed_distance",
    "signed_distance_kernel",
    "support",
    "support_kernel",
    "vertices",
]

DEFAULT_RTOL = 1e-10
"""Relative tolerance below which a subset of generators or a singular value counts as zero.

A (d-1)-subset is degenerate when the generalized cross product of its unit-length columns
(the (d-1)-volume they span, in ``[0, 1]``) is at most ``rtol``; a left-singular direction of
the effective generators is null when its singular value is at most ``rtol`` times the
largest. Both tests are scale-free, so the default suits wrenches in newtons as well as
accelerations.
"""

DEFAULT_TOL = 1e-9
"""Containment tolerance of :func:`contains`, relative to the size of the zonotope."""


@dataclass(frozen=True)
class Facets:
    """H-representation ``{ z : normals @ z <= offsets }`` of a batch of zonotopes.

    Attributes
    ----------
    normals : ndarray, shape (..., F, d)
        Outward unit normals; rows that are not ``valid`` are zero.
    offsets : ndarray, shape (..., F)
        Support values ``h(n) = max_{z in Z} n.z``.
    valid : ndarray of bool, shape (..., F)
        Which rows are facets. ``F = 2 C(m, d-1) + 2 d`` is fixed by ``(d, m)`` so that
        zonotopes with different degeneracies still stack in one batch.

    Notes
    -----
    Rows are laid out as ``[n_1 .. n_C, -n_1 .. -n_C, u_1 .. u_d, -u_1 .. -u_d]``: the
    ``C = C(m, d-1)`` cross-product normals and their negatives, then the left-singular
    directions ``u_k`` of the effective generators ``g_i (upper_i - lower_i)`` and their
    negatives. The latter are valid only along null directions, i.e. when the set is flat
    (has no interior); their offset is ``n.`` of the set's midpoint, so the signed distance
    of a flat set is ``-|n.(p - midpoint)| <= 0`` exactly. A set flat in k >= 2 directions
    has no canonical null basis (the SVD's is any rotation of it, picked by rounding), so
    the rows are basis-free (:func:`_canonical_null`): the null-space projector's columns,
    normalized, with the direction of the midpoint's null component in place of the longest,
    which makes the origin's distance ``-|P midpoint|`` (to the set's affine hull), as for
    k = 1.
    """

    normals: np.ndarray
    offsets: np.ndarray
    valid: np.ndarray

    @property
    def flat(self) -> np.ndarray:
        """Whether each zonotope is flat (no interior), shape ``(...)``."""
        return _flat(self.valid, self.normals.shape[-1])


def _flat(valid: Any, d: int) -> np.ndarray:
    """A set is flat when one of its null-direction rows (the last ``d``) is valid."""
    return np.asarray(np.asarray(valid)[..., -d:].any(axis=-1))


# ---------------------------------------------------------------------------------------------
# Kernels (jnp in, jnp out; shapes are static so they jit and vmap)
# ---------------------------------------------------------------------------------------------


@functools.cache
def _subsets(m: int, k: int) -> np.ndarray:
    """All k-subsets of ``range(m)`` as a static index array, shape ``(C(m, k), k)``."""
    combos = list(itertools.combinations(range(m), k))
    return np.array(combos, dtype=np.intp).reshape(len(combos), k)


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


def _lead_sum(x: Array) -> Array:
    """``x.sum(axis=0)`` as a chain of adds: XLA on CPU runs reductions across the leading
    axis of batch-last arrays far slower than elementwise chains (measured ~30x)."""
    return functools.reduce(jnp.add, [x[i] for i in range(x.shape[0])])


def _pow2_factor(largest: Array) -> Array:
    """``2^-e`` with ``2^(e-1) <= largest < 2^e`` (1 where ``largest`` is 0 or not finite):
    multiplying by it is exact, and brings the largest entry into [0.5, 1), so sums of
    squares neither underflow (generators of 1e-258) nor overflow (1e250). Directions are
    invariant to it bit for bit (a power of two only shifts exponents)."""
    _, e = jnp.frexp(jnp.where(jnp.isfinite(largest) & (largest > 0), largest, 1.0))
    return jnp.ldexp(jnp.ones_like(largest), -jnp.clip(e, -1000, 1000))


def _normalized(extents: Array) -> Array:
    """``extents (..., d, m)`` times :func:`_pow2_factor` of each set's largest entry."""
    largest = jnp.max(jnp.abs(extents), axis=(-2, -1), initial=0.0)
    return extents * _pow2_factor(largest)[..., None, None]


def _unit_rows(components: Array, rtol: float | Array) -> tuple[Array, Array]:
    """Vectors with their components on the leading axis, ``(d, ...)``, scaled to unit
    length where longer than ``rtol`` and zero elsewhere; also which were, ``(...)``."""
    size = jnp.sqrt(_lead_sum(components**2))
    valid = size > rtol
    unit = components / jnp.where(valid, size, 1.0)
    return jnp.where(valid, unit, 0.0), valid


def _cross_normals(extents: Array, rtol: float | Array) -> tuple[Array, Array]:
    """Unit normals of the hyperplanes spanned by every (d-1)-subset of generators, from all
    (d-1) x (d-1) minors of the generators scaled to unit length.

    Unit columns make the cross product's length the sine-volume of the subset, in [0, 1],
    so one relative threshold serves every scale; zero columns stay zero and so make every
    subset containing them degenerate.

    Parameters
    ----------
    extents : Array, shape (..., d, m)
    rtol : float

    Returns
    -------
    normals : Array, shape (..., C, d)
        Zero where the subset is degenerate; subsets in ``itertools.combinations`` order.
    valid : Array of bool, shape (..., C)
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
    normals, valid = _unit_rows(jnp.moveaxis(signs * minors[..., ::-1, :], -2, 0), rtol)
    return jnp.moveaxis(normals, 0, -1), valid


def cross_normals(extents: Array, rtol: float | Array) -> tuple[Array, Array]:
    """The cross-product facet normals of every (d-1)-subset, batch-first, without the SVD
    of :func:`directions_kernel`: differentiable, for :mod:`cablecap.design`, which
    optimises sets that are not flat. Shapes as :func:`_cross_normals`: extents
    ``(..., d, m)`` -> normals ``(..., C, d)``, valid ``(..., C)``."""
    return _cross_normals(extents, rtol)


def _null_directions(extents: Array, rtol: float | Array) -> tuple[Array, Array]:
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
    extents = _normalized(extents)  # directions do not depend on the scale: remove it
    cross, cross_valid = _cross_normals(extents, rtol)
    null, null_valid = _null_directions(extents, rtol)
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


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["normals", "valid", "reach", "lengths", "trusted"],
    meta_fields=[],
)
@dataclass(frozen=True)
class FacetRows:
    """The cross-product facet normals of a batch of zonotopes, batch last (the entries are
    arrays over the batch, see :mod:`cablecap._soa`), from :func:`householder_facets`.

    Attributes
    ----------
    normals : C unit normals of d entries each (zero where not valid), in the order of
        :func:`_subsets` ``(m, d - 1)``.
    valid : C flags.
    reach : per normal, ``n.u_i`` for the unit extents ``u_i`` where known in closed form
        (``m <= d + 1``: nonzero for the one or two generators outside the subset only,
        so the support needs no dot products), else None.
    lengths : the m extents' lengths ``|x_i|``.
    trusted : which sets the construction holds for (see :data:`TRUST_MARGIN`); false where
        the extents are not finite. Use :func:`directions_kernel` for the others.
    """

    normals: list[list[Array]]
    valid: list[Array]
    reach: list[dict[int, Array]] | None
    lengths: list[Array]
    trusted: Array


def _householder_qr(a: soa.Mat) -> tuple[soa.Mat, list[tuple[soa.Vec, Array]]]:
    """Householder QR of a ``p x k`` nested-list matrix (``p >= k``), unrolled: returns the
    matrix with R in its upper triangle (entries below it are not meaningful) and the
    reflectors ``(v, beta)``, ``H_c = I - beta v v^T`` acting on rows ``c..p-1``."""
    a = [list(row) for row in a]
    p, k = len(a), len(a[0])
    reflectors = []
    for c in range(k):
        col = [a[r][c] for r in range(c, p)]
        size = jnp.sqrt(soa.dot(col, col))
        alpha = -jnp.where(col[0] >= 0, 1.0, -1.0) * size
        v = [col[0] - alpha, *col[1:]]
        norm2 = soa.dot(v, v)
        beta = jnp.where(norm2 > 0, 2.0 / jnp.where(norm2 > 0, norm2, 1.0), 0.0)
        for c2 in range(c + 1, k):
            w = beta * soa.dot(v, [a[r][c2] for r in range(c, p)])
            for r in range(c, p):
                a[r][c2] = soa.sub(a[r][c2], soa.mul(v[r - c], w))
        a[c][c] = alpha
        reflectors.append((v, beta))
        a, reflectors = soa.barrier((a, reflectors))
    return a, reflectors


def _q_times(reflectors: list[tuple[soa.Vec, Array]], vec: Sequence[soa.Scalar]) -> soa.Vec:
    """``Q vec`` for ``Q = H_0 H_1 ...``: the reflectors applied last to first."""
    out = list(vec)
    for c, (v, beta) in reversed(list(enumerate(reflectors))):
        w = soa.mul(beta, soa.dot(v, out[c:]))
        if isinstance(w, float) and w == 0.0:
            continue
        out[c:] = [soa.sub(o, soa.mul(vr, w)) for o, vr in zip(out[c:], v, strict=True)]
        out = soa.barrier(out)
    return out


def _q_columns(reflectors: list[tuple[soa.Vec, Array]], p: int, width: int) -> soa.Mat:
    """The first ``width`` columns of ``Q = H_0 H_1 ...``, as a ``p x width`` matrix."""
    eye = [[1.0 if r == k else 0.0 for r in range(p)] for k in range(width)]
    return soa.transpose([_q_times(reflectors, e) for e in eye])


def _back_substitute(r_mat: soa.Mat, inv_diag: list[Array], b: Sequence[soa.Scalar]) -> soa.Vec:
    """``R^-1 b`` for the upper triangle of ``r_mat`` (d x d)."""
    d = len(inv_diag)
    x: soa.Vec = [0.0] * d
    for r in reversed(range(d)):
        rest = soa.total([soa.mul(r_mat[r][k], x[k]) for k in range(r + 1, d)])
        x[r] = soa.mul(soa.sub(b[r], rest), inv_diag[r])
    return x


#: Without normalization, :func:`householder_facets` trusts only sets whose extents'
#: overall size lies within these bounds: their squares can then neither underflow nor
#: overflow (the certificate keeps every column within 1e-6 of the largest).
SAFE_SCALE = (1e-140, 1e140)


def _lapack_certificate(unit_rows: soa.Mat, like: Array) -> tuple[list[Array], Array]:
    """R's diagonal (d entries) and ``|R^-1|_F`` of ``U^T = Q R`` (``unit_rows``, m x d
    nested lists over the batch ``like.shape``) by LAPACK's QR and triangular solve."""
    d = len(unit_rows[0])
    ut = jnp.moveaxis(soa.stack_mat(unit_rows, like), (0, 1), (-2, -1))  # (..., m, d)
    r_arr = jnp.linalg.qr(ut, mode="r")  # (..., d, d)
    diag = list(jnp.moveaxis(jnp.diagonal(r_arr, axis1=-2, axis2=-1), -1, 0))
    eye = jnp.broadcast_to(jnp.eye(d, dtype=r_arr.dtype), r_arr.shape)
    inverse = jax.scipy.linalg.solve_triangular(r_arr, eye, lower=False)
    return diag, jnp.sqrt(jnp.sum(inverse * inverse, axis=(-2, -1)))


def householder_facets(
    x: soa.Mat, rtol: float | Array, *, normalize: bool = True, lapack: bool = False
) -> FacetRows:
    """Facet normals of zonotopes with extents ``x`` (d x m entries, ``m >= d >= 2``) from
    one Householder QR of the unit columns, unrolled: no LAPACK call (unless ``lapack``), no
    pivoting, every step elementwise over the batch.

    With unit columns ``U = R^T Q_1^T`` (``U^T = Q R``), the rows of ``pinv U`` are
    ``p_i = R^-1 Q_1[i]`` and, for ``m = d + 1``, ``z = Q[:, d]`` spans ``ker U``. Since
    ``p_i . u_l = delta_il - z_i z_l``, the (d-1)-subset leaving out columns ``j < k`` has
    the normal ``n = z_k p_j - z_j p_k``, with ``n.u_j = z_k``, ``n.u_k = -z_j`` and
    ``n.u_l = 0`` on the subset; by Jacobi's complementary-minor theorem the generalized
    cross product of the subset's unit columns is ``|det R| n``, so validity is decided
    exactly as in :func:`_cross_normals` (``|det R| |n| > rtol``). For ``m = d`` the
    subset leaving out ``k`` has ``p_k`` (``p_k . u_l = delta_kl``). For ``m > d + 1`` the
    QR only certifies the set (no normals: see :func:`scan_margins`).

    ``normalize`` first scales every set by a power of two (:func:`_pow2_factor`), exact and
    scale-invariant; without it (the hot path of :mod:`cablecap.metrics`, ~13 % faster)
    sets outside :data:`SAFE_SCALE` are left untrusted, for the caller's general kernel
    (which normalizes) to decide.

    ``lapack`` (``m > d + 1`` only, where the QR only certifies the set) factors by LAPACK's
    batched QR and triangular solve instead: the same certificate to rounding, for robots
    of many coordinates, whose unrolled ``m x d`` QR takes XLA seconds to compile
    (BioBiped's 18 x 9: ~4 s of its first pose). jaxlib >= 0.11.1 runs batched LAPACK
    calls safely from many threads (see :func:`cablecap.metrics._kappa_dense`).
    """
    d, m = len(x), len(x[0])
    like = next(e for row in x for e in row if not isinstance(e, float))
    factor: Array | float = 1.0
    if normalize:
        absolute = [jnp.abs(e) for row in x for e in row]
        factor = _pow2_factor(functools.reduce(jnp.maximum, absolute, 0.0 * like))
        x = [[soa.mul(e, factor) for e in row] for row in x]  # exact: normals unchanged
    scaled = [jnp.sqrt(soa.dot([row[i] for row in x], [row[i] for row in x])) for i in range(m)]
    safe = [jnp.where(n > 0, n, 1.0) for n in scaled]
    lengths = [n / factor for n in scaled] if normalize else scaled  # exact: a power of two
    # U^T (m x d): the unit columns as rows.
    unit_rows: soa.Mat = [[row[i] / safe[i] for row in x] for i in range(m)]
    diag: list[Array]
    if lapack and m > d + 1:
        diag, inv_fro = _lapack_certificate(unit_rows, like)
    else:
        r_mat, reflectors = _householder_qr(unit_rows)
        diag = [soa.as_array(r_mat[c][c], safe[0]) for c in range(d)]
        inv_diag = [1.0 / jnp.where(r != 0, r, 1.0) for r in diag]
        if m <= d + 1:
            q = _q_columns(reflectors, m, m)
            # p_i = R^-1 Q_1[i]; the p_i carry |R^-1|_F too (Q_1 has orthonormal columns).
            pinv = soa.barrier([_back_substitute(r_mat, inv_diag, q[i][:d]) for i in range(m)])
            inv_fro = jnp.sqrt(soa.total([soa.dot(p, p) for p in pinv]))
        else:
            eye = [[1.0 if i == j else 0.0 for i in range(d)] for j in range(d)]
            columns = [_back_substitute(r_mat, inv_diag, e) for e in eye]  # of R^-1
            inv_fro = jnp.sqrt(soa.total([soa.dot(c, c) for c in columns]))
    det = jnp.abs(functools.reduce(jnp.multiply, diag))
    shortest = functools.reduce(jnp.minimum, scaled)
    spread = jnp.sqrt(soa.total([n * n for n in scaled]))
    trusted = shortest > TRUST_MARGIN * rtol * inv_fro * spread  # NaN: False
    trusted = trusted & functools.reduce(jnp.logical_and, [r != 0 for r in diag])
    if not normalize:
        trusted = trusted & (spread > SAFE_SCALE[0]) & (spread < SAFE_SCALE[1])
    if m > d + 1:
        return FacetRows([], [], None, lengths, trusted)
    subsets = _subsets(m, d - 1)
    normals, valid, reach = [], [], []
    z = [q[i][d] for i in range(m)] if m == d + 1 else None
    for subset in subsets:
        left = sorted(set(range(m)) - set(subset.tolist()))
        if z is None:
            (k,) = left
            n: list[soa.Scalar] = list(pinv[k])
            hits: dict[int, soa.Scalar] = {k: 1.0}
        else:
            j, k = left
            n = [
                soa.sub(soa.mul(z[k], pj), soa.mul(z[j], pk))
                for pj, pk in zip(pinv[j], pinv[k], strict=True)
            ]
            hits = {j: z[k], k: soa.neg(z[j])}
        size = jnp.sqrt(soa.dot(n, n))
        ok = det * size > rtol
        scale = jnp.where(ok, 1.0 / jnp.where(size > 0, size, 1.0), 0.0)
        normals.append([soa.as_array(n_a, det) * scale for n_a in n])
        valid.append(ok)
        reach.append({i: soa.as_array(h, det) * scale for i, h in hits.items()})
    # A flat set has no facet among these: never trusted.
    trusted = trusted & functools.reduce(jnp.logical_or, valid)
    return FacetRows(normals, valid, reach, lengths, trusted)


def _fast_directions(extents: Array, rtol: float | Array) -> tuple[Directions, Array]:
    """:func:`householder_facets` of a batch-first batch ``extents (B, d, m)`` (the minors'
    normals for ``m > d + 1``), as :data:`Directions` ``(B, ...)`` of sets that are not flat,
    and ``trusted (B,)``."""
    nb, d, m = extents.shape
    extents = _normalized(extents)
    rows = householder_facets([[extents[:, a, i] for i in range(m)] for a in range(d)], rtol)
    if m > d + 1:
        cross, valid = _cross_normals(extents, rtol)
        trusted = rows.trusted & valid.any(axis=-1)
    else:
        cross = jnp.stack([jnp.stack(n, axis=-1) for n in rows.normals], axis=1)
        valid, trusted = jnp.stack(rows.valid, axis=1), rows.trusted
    none = jnp.zeros((nb, d, d), dtype=extents.dtype), jnp.zeros((nb, d), dtype=bool)
    return Directions(cross, valid, *none), trusted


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
    :func:`_cross_normals`. Both margins are ``inf`` where no subset is valid.
    """
    d, m = len(x), len(x[0])
    like = next(e for row in x for e in row if not isinstance(e, float))
    ex = jnp.stack([soa.stack(row, like) for row in x])  # (d, m, B)
    gs = jnp.stack([soa.stack(row, like) for row in g])
    centre = soa.stack(c0, like)  # (d, B)
    # Unit columns from a copy scaled by a power of two (see _pow2_factor): no underflow.
    ex_s = ex * _pow2_factor(jnp.max(jnp.abs(ex), axis=(0, 1)))
    size = jnp.sqrt(functools.reduce(jnp.add, [ex_s[a] ** 2 for a in range(d)]))  # (m, B)
    unit = ex_s / jnp.where(size > 0, size, 1.0)
    subsets = _subsets(m, d - 1)
    per_step = min(SCAN_SUBSETS, len(subsets))
    steps = -(-len(subsets) // per_step)
    # Padded with repeats of the last subset: a repeated facet changes no minimum.
    pad = np.repeat(subsets[-1:], steps * per_step - len(subsets), axis=0)
    table = jnp.asarray(np.concatenate([subsets, pad]).reshape(steps, per_step, d - 1))
    last = [1.0 if a == d - 1 else 0.0 for a in range(d)]

    def step(k: Array, best: tuple[Array, Array]) -> tuple[Array, Array]:
        picked = jnp.take(unit, table[k], axis=1)  # (d, K, d-1, B)
        r_mat, reflectors = _householder_qr(
            [[picked[a, :, c] for c in range(d - 1)] for a in range(d)]
        )
        normal = _q_times(reflectors, last)  # d entries (K, B), orthogonal to the subset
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
_fast_jit = jax.jit(_fast_directions)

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


def _canonical_null(null: Array, midpoint: Array) -> tuple[Array, Array]:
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
    null, null_valid = _canonical_null(null, midpoint)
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


_facets_jit = jax.jit(facets_kernel)


def _checked_facets(
    gens: np.ndarray, low: np.ndarray, high: np.ndarray, mid: np.ndarray, rtol: float
) -> FacetArrays:
    """:func:`facets_kernel` of validated arrays, with the fast :func:`facet_directions`."""
    directions = facet_directions(jnp.asarray(gens * (high - low)[..., None, :]), rtol)
    return _facets_jit(gens, low, high, mid, rtol=rtol, directions=directions)


_signed_distance_jit = jax.jit(signed_distance_kernel)
_support_jit = jax.jit(support_kernel)


# ---------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------


def _finite(name: str, value: Any, min_ndim: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be a real array: {err}") from err
    if array.ndim < min_ndim:
        raise InputError(f"{name} must have at least {min_ndim} axes, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite entries")
    return array


def _batch(**arrays: tuple[int, ...]) -> tuple[int, ...]:
    try:
        return tuple(np.broadcast_shapes(*arrays.values()))
    except ValueError as err:
        listed = ", ".join(f"{name} {shape}" for name, shape in arrays.items())
        raise InputError(f"batch axes do not broadcast: {listed}") from err


def _zonotope(
    generators: Any, lower: Any, upper: Any, center: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Checked float64 arrays ``(G, lower, upper, center)`` and their common batch shape."""
    gens = _finite("generators", generators, 2)
    d, m = gens.shape[-2:]
    if d == 0:
        raise InputError("generators must have at least one row (dimension d >= 1)")
    low = _finite("lower", lower, 1)
    high = _finite("upper", upper, 1)
    for name, bound in (("lower", low), ("upper", high)):
        if bound.shape[-1] != m:
            raise InputError(
                f"{name} has shape {bound.shape}, expected (..., {m}) for generators of shape "
                f"{gens.shape}"
            )
    mid = np.zeros(d) if center is None else _finite("center", center, 1)
    if mid.shape[-1] != d:
        raise InputError(
            f"center has shape {mid.shape}, expected (..., {d}) for generators of shape "
            f"{gens.shape}"
        )
    batch = _batch(
        generators=gens.shape[:-2],
        lower=low.shape[:-1],
        upper=high.shape[:-1],
        center=mid.shape[:-1],
    )
    low_b, high_b = np.broadcast_arrays(low, high)
    crossed = np.argwhere(low_b > high_b)
    if crossed.size:
        where = tuple(int(i) for i in crossed[0])
        raise InputError(
            f"lower > upper at index {where}: lower={low_b[where]}, upper={high_b[where]}"
        )
    return gens, low, high, mid, batch


def _points(name: str, points: Any, d: int) -> np.ndarray:
    array = _finite(name, points, 2)
    if array.shape[-1] != d:
        raise InputError(f"{name} has shape {array.shape}, expected (..., P, {d})")
    return array


def _radius(gens: np.ndarray, low: np.ndarray, high: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """Bound on ``|z|`` over the zonotope, shape ``(...)``: the scale rounding errors live at."""
    reach = _norm(gens, axis=-2) * np.maximum(np.abs(low), np.abs(high))
    return _norm(mid, axis=-1) + reach.sum(axis=-1)


def _norm(x: np.ndarray, axis: int) -> np.ndarray:
    """``np.linalg.norm(x, axis=axis)`` without underflow or overflow of the squares."""
    top = np.max(np.abs(x), axis=axis, keepdims=True, initial=0.0)
    safe = np.where(top > 0, top, 1.0)
    return np.linalg.norm(x / safe, axis=axis) * np.squeeze(safe, axis=axis)


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


@float64
def facets(
    generators: Any, lower: Any, upper: Any, center: Any = None, *, rtol: float = DEFAULT_RTOL
) -> Facets:
    """H-representation of zonotopes ``{ c + G f : lower <= f <= upper }``.

    Parameters
    ----------
    generators : array, shape (..., d, m)
    lower, upper : array, shape (..., m)
        Per-generator bounds, ``lower <= upper``.
    center : array, shape (..., d), optional
        Offset ``c``; the origin when omitted.
    rtol : float
        Degeneracy threshold, see :data:`DEFAULT_RTOL`.

    Returns
    -------
    Facets
        Arrays of shape ``(..., F, d)``, ``(..., F)`` and ``(..., F)`` with
        ``F = 2 C(m, d-1) + 2 d`` and ``...`` the broadcast batch shape.

    Raises
    ------
    InputError
        On mismatched shapes, non-broadcasting batch axes, non-finite entries or
        ``lower > upper``.
    """
    gens, low, high, mid, _ = _zonotope(generators, lower, upper, center)
    normals, offsets, valid = _checked_facets(gens, low, high, mid, rtol)
    return Facets(np.asarray(normals), np.asarray(offsets), np.asarray(valid))


@float64
def signed_distance(facets: Facets, points: Any) -> np.ndarray:
    """Signed facet distance of points to zonotopes, positive inside.

    Parameters
    ----------
    facets : Facets
        From :func:`facets`, batch shape ``(...)``.
    points : array, shape (..., P, d)

    Returns
    -------
    ndarray, shape (..., P)
        ``min`` over valid facets of ``h(n) - n.p``. For a full-dimensional set this is the
        distance to the boundary inside and minus the largest facet violation outside; for a
        flat set it is ``<= 0`` everywhere and ``< 0`` off the set's affine hull.
    """
    d = facets.normals.shape[-1]
    pts = _points("points", points, d)
    _batch(facets=facets.offsets.shape[:-1], points=pts.shape[:-2])
    return np.asarray(_signed_distance_jit(facets.normals, facets.offsets, facets.valid, pts))


@float64
def distance_to_zonotope(
    generators: Any,
    lower: Any,
    upper: Any,
    center: Any,
    points: Any,
    *,
    rtol: float = DEFAULT_RTOL,
) -> np.ndarray:
    """:func:`signed_distance` of ``points``, shape (..., P, d), straight from generators.

    Same parameters as :func:`facets` (``center`` may be ``None``); returns shape (..., P).
    """
    return signed_distance(facets(generators, lower, upper, center, rtol=rtol), points)


@float64
def support(generators: Any, lower: Any, upper: Any, center: Any, directions: Any) -> np.ndarray:
    """Support function ``h(n) = max_{z in Z} n.z`` of zonotopes.

    Parameters
    ----------
    generators : array, shape (..., d, m)
    lower, upper : array, shape (..., m)
    center : array, shape (..., d) or None
    directions : array, shape (..., K, d)

    Returns
    -------
    ndarray, shape (..., K)
    """
    gens, low, high, mid, batch = _zonotope(generators, lower, upper, center)
    dirs = _points("directions", directions, gens.shape[-2])
    _batch(zonotope=batch, directions=dirs.shape[:-2])
    return np.asarray(_support_jit(gens, low, high, mid, dirs))


@float64
def contains(
    generators: Any,
    lower: Any,
    upper: Any,
    center: Any,
    points: Any,
    *,
    tol: float = DEFAULT_TOL,
    rtol: float = DEFAULT_RTOL,
) -> np.ndarray:
    """Whether points lie in zonotopes.

    Parameters
    ----------
    generators : array, shape (..., d, m)
    lower, upper : array, shape (..., m)
    center : array, shape (..., d) or None
    points : array, shape (..., P, d)
    tol : float
        Slack relative to ``R = |c| + sum_i |g_i| max(|lower_i|, |upper_i|)``, a bound on
        ``|z|`` over the set: a full-dimensional set contains ``p`` when the signed distance
        is at least ``-tol R``; a flat one when some point of the set is within ``tol R`` of
        ``p`` in the max-norm.
    rtol : float
        Degeneracy threshold, see :data:`DEFAULT_RTOL`.

    Returns
    -------
    ndarray of bool, shape (..., P)

    Notes
    -----
    The facet distance of a flat set only tells whether ``p`` is on its affine hull, so flat
    sets are decided by a linear program per point (``G f = p - c`` within bounds), which is
    exact but slow; it is meant for checks, not for the hot path.
    """
    gens, low, high, mid, batch = _zonotope(generators, lower, upper, center)
    d = gens.shape[-2]
    pts = _points("points", points, d)
    batch = _batch(zonotope=batch, points=pts.shape[:-2])
    normals, offsets, valid = _checked_facets(gens, low, high, mid, rtol)
    distance = np.asarray(_signed_distance_jit(normals, offsets, valid, pts))
    radius = _radius(gens, low, high, mid)
    inside = distance >= -tol * radius[..., None]
    flat = np.broadcast_to(_flat(valid, d), batch)
    for index in map(tuple, np.argwhere(flat)):
        inside[index] = _contains_flat(
            np.broadcast_to(gens, (*batch, *gens.shape[-2:]))[index],
            np.broadcast_to(low, (*batch, low.shape[-1]))[index],
            np.broadcast_to(high, (*batch, high.shape[-1]))[index],
            np.broadcast_to(mid, (*batch, d))[index],
            np.broadcast_to(pts, (*batch, *pts.shape[-2:]))[index],
            tol,
        )
    return inside


def _contains_flat(
    gens: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    mid: np.ndarray,
    pts: np.ndarray,
    tol: float,
) -> np.ndarray:
    """Containment in one zonotope by minimising the max-norm residual of ``G f = p - c``.

    Variables are ``s in [0, 1]^m`` with ``f = lower + (upper - lower) s``, and the problem is
    divided by the radius, so that HiGHS's absolute tolerances act as relative ones.
    """
    from scipy.optimize import linprog  # lazily: 0.25 s of every CLI call otherwise

    d, m = gens.shape
    radius = float(_radius(gens, low, high, mid))
    unit = radius if radius > 0 else 1.0
    extents = gens * (high - low) / unit
    targets = (pts - mid - gens @ low) / unit
    ones = np.ones((d, 1))
    a_ub = np.block([[extents, -ones], [-extents, -ones]])
    cost = np.r_[np.zeros(m), 1.0]
    bounds = [(0.0, 1.0)] * m + [(0.0, None)]
    inside = np.empty(len(pts), dtype=bool)
    for k, target in enumerate(targets):
        result = linprog(
            cost, A_ub=a_ub, b_ub=np.r_[target, -target], bounds=bounds, method="highs"
        )
        if result.x is None:
            raise SolverError(f"containment LP failed at point {k}: {result.message}")
        # The LP's own objective may undershoot by HiGHS's feasibility tolerance (1e-7),
        # so the decision rests on the residual of the clipped solution, recomputed here.
        share = np.clip(result.x[:m], 0.0, 1.0)
        inside[k] = np.max(np.abs(extents @ share - target), initial=0.0) <= tol
    return inside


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
    gens, low, high, mid, batch = _zonotope(generators, lower, upper, center)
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
    for i, j in _subsets(unit.shape[1], 2):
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
