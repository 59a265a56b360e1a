"""Batch-last facet normals by one Householder QR for ``m <= d + 1`` generators (entries over
the batch, :mod:`cablecap._soa`), with a certificate of when to trust them."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import jax
import jax.numpy as jnp
from jax import Array

from cablecap import _soa as soa

from ._directions import TRUST_MARGIN, Directions, cross_normals, normalized, pow2_factor
from ._zonotope import generator_subsets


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
        :func:`generator_subsets` ``(m, d - 1)``.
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


def householder_qr(a: soa.Mat) -> tuple[soa.Mat, list[tuple[soa.Vec, Array]]]:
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


def q_times(reflectors: list[tuple[soa.Vec, Array]], vec: Sequence[soa.Scalar]) -> soa.Vec:
    """``Q vec`` for ``Q = H_0 H_1 ...``: the reflectors applied last to first."""
    out = list(vec)
    for c, (v, beta) in reversed(list(enumerate(reflectors))):
        w = soa.mul(beta, soa.dot(v, out[c:]))
        if isinstance(w, float) and w == 0.0:
            continue
        out[c:] = [soa.sub(o, soa.mul(vr, w)) for o, vr in zip(out[c:], v, strict=True)]
        out = soa.barrier(out)
    return out


def q_columns(reflectors: list[tuple[soa.Vec, Array]], p: int, width: int) -> soa.Mat:
    """The first ``width`` columns of ``Q = H_0 H_1 ...``, as a ``p x width`` matrix."""
    eye = [[1.0 if r == k else 0.0 for r in range(p)] for k in range(width)]
    return soa.transpose([q_times(reflectors, e) for e in eye])


def back_substitute(r_mat: soa.Mat, inv_diag: list[Array], b: Sequence[soa.Scalar]) -> soa.Vec:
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


def lapack_certificate(unit_rows: soa.Mat, like: Array) -> tuple[list[Array], Array]:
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
    exactly as in :func:`cross_normals` (``|det R| |n| > rtol``). For ``m = d`` the
    subset leaving out ``k`` has ``p_k`` (``p_k . u_l = delta_kl``). For ``m > d + 1`` the
    QR only certifies the set (no normals: see :func:`scan_margins`).

    ``normalize`` first scales every set by a power of two (:func:`pow2_factor`), exact and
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
        factor = pow2_factor(functools.reduce(jnp.maximum, absolute, 0.0 * like))
        x = [[soa.mul(e, factor) for e in row] for row in x]  # exact: normals unchanged
    scaled = [jnp.sqrt(soa.dot([row[i] for row in x], [row[i] for row in x])) for i in range(m)]
    safe = [jnp.where(n > 0, n, 1.0) for n in scaled]
    lengths = [n / factor for n in scaled] if normalize else scaled  # exact: a power of two
    # U^T (m x d): the unit columns as rows.
    unit_rows: soa.Mat = [[row[i] / safe[i] for row in x] for i in range(m)]
    diag: list[Array]
    if lapack and m > d + 1:
        diag, inv_fro = lapack_certificate(unit_rows, like)
    else:
        r_mat, reflectors = householder_qr(unit_rows)
        diag = [soa.as_array(r_mat[c][c], safe[0]) for c in range(d)]
        inv_diag = [1.0 / jnp.where(r != 0, r, 1.0) for r in diag]
        if m <= d + 1:
            q = q_columns(reflectors, m, m)
            # p_i = R^-1 Q_1[i]; the p_i carry |R^-1|_F too (Q_1 has orthonormal columns).
            pinv = soa.barrier([back_substitute(r_mat, inv_diag, q[i][:d]) for i in range(m)])
            inv_fro = jnp.sqrt(soa.total([soa.dot(p, p) for p in pinv]))
        else:
            eye = [[1.0 if i == j else 0.0 for i in range(d)] for j in range(d)]
            columns = [back_substitute(r_mat, inv_diag, e) for e in eye]  # of R^-1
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
    subsets = generator_subsets(m, d - 1)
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


def fast_directions(extents: Array, rtol: float | Array) -> tuple[Directions, Array]:
    """:func:`householder_facets` of a batch-first batch ``extents (B, d, m)`` (the minors'
    normals for ``m > d + 1``), as :data:`Directions` ``(B, ...)`` of sets that are not flat,
    and ``trusted (B,)``."""
    nb, d, m = extents.shape
    extents = normalized(extents)
    rows = householder_facets([[extents[:, a, i] for i in range(m)] for a in range(d)], rtol)
    if m > d + 1:
        cross, valid = cross_normals(extents, rtol)
        trusted = rows.trusted & valid.any(axis=-1)
    else:
        cross = jnp.stack([jnp.stack(n, axis=-1) for n in rows.normals], axis=1)
        valid, trusted = jnp.stack(rows.valid, axis=1), rows.trusted
    none = jnp.zeros((nb, d, d), dtype=extents.dtype), jnp.zeros((nb, d), dtype=bool)
    return Directions(cross, valid, *none), trusted
