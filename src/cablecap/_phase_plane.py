"""The phase plane of a motion along a line or curve in joint space: shared by
:mod:`cablecap.timeopt` (time-optimal path scaling) and :mod:`cablecap.braking`.

With u = sdd and x = sd^2, the wrench a motion q(s(t)) needs is affine in (u, x),
``w = a u + b x + c`` (see :mod:`cablecap.timeopt`), and the facets ``n_k . w <= h_k`` of
the available wrench set W (:func:`cablecap.sets.facets`) turn into linear constraints
``(n_k . a) u + (n_k . b) x <= h_k - n_k . c`` on (u, x). Their feasible set is a
polygon; its projection on x is found by Fourier-Motzkin elimination of u
(:func:`x_range`), its cut at a given x is an interval of u (:func:`u_range`), exactly,
with no LP solver and no tolerance.

:func:`point_rows` and :func:`mirrored` take numpy or JAX arrays (traced inside ``jit``
too) and compute with the library of their input: :mod:`cablecap.braking` builds its rows
in a compiled program with them.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .sets import Facets, facets

__all__ = ["FACET_BLOCK", "FREE", "Rows", "mirrored", "point_rows", "u_range", "wrench_facets"]
__all__ += ["x_range"]

#: Poses per call of the facet kernel (see :func:`wrench_facets`).
FACET_BLOCK = 256

#: The right side of a constraint that is not a facet (0 u + 0 x <= FREE): finite, so
#: that weights of 0 times it stay 0 in the elimination.
FREE = 1e300


def _xp(*arrays: Any) -> ModuleType:
    """jax.numpy where any input is a JAX array (or a tracer), else numpy."""
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


class Rows(NamedTuple):
    """Constraints ``a u + b x <= c`` in mirrored pairs, arrays of shape (..., 2, H): row
    ``[0, k]`` and row ``[1, k]`` come from the facet normals n and -n of one direction
    (so ``a[1] = -a[0]``), ordered so that ``a[0] >= 0 >= a[1]``. Halving the rows this
    way leaves only H x H pairs to the elimination of u, not (2H)^2."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def join(self, other: Rows) -> Rows:
        """Both sets of rows, side by side."""
        return Rows(*(np.concatenate([x, y], axis=-1) for x, y in zip(self, other, strict=True)))


def mirrored(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Rows:
    """Rows ``(..., 2, H)`` ordered so that the first of each pair has ``a >= 0``."""
    xp = _xp(a, b, c)
    flip = a[..., 0, :] < 0
    return Rows(*(xp.where(flip[..., None, :], x[..., ::-1, :], x) for x in (a, b, c)))


def x_range(rows: Rows) -> tuple[np.ndarray, np.ndarray]:
    """The x-interval of the polygons ``{(u, x) : a_r u + b_r x <= c_r for every r}``.

    Fourier-Motzkin elimination of u: a row p with a_p = alpha > 0 and a row q with
    a_q = -beta < 0 combine, with the weights beta and alpha, into
    ``(beta b_p + alpha b_q) x <= beta c_p + alpha c_q``; with the rows free of u these
    are exactly the projection's constraints (a row with a = 0 among the pairs only adds
    a positive multiple of itself).

    Parameters
    ----------
    rows : Rows, arrays of shape (..., 2, H)

    Returns
    -------
    lo, hi : array, shape (...,) — ``lo > hi`` where the polygon is empty.
    """
    alpha, beta = rows.a[..., 0, :, None], -rows.a[..., 1, None, :]
    b_up, b_down = rows.b[..., 0, :, None], rows.b[..., 1, None, :]
    c_up, c_down = rows.c[..., 0, :, None], rows.c[..., 1, None, :]
    flat = (*rows.a.shape[:-2], -1)
    free = rows.a == 0
    coef = np.concatenate(
        [(beta * b_up + alpha * b_down).reshape(flat), np.where(free, rows.b, 0.0).reshape(flat)],
        axis=-1,
    )
    rhs = np.concatenate(
        [(beta * c_up + alpha * c_down).reshape(flat), np.where(free, rows.c, 0.0).reshape(flat)],
        axis=-1,
    )
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = rhs / coef
    hi = np.min(ratio, axis=-1, where=coef > 0, initial=np.inf)
    lo = np.max(ratio, axis=-1, where=coef < 0, initial=-np.inf)
    broken = np.any((coef == 0) & (rhs < 0), axis=-1)
    return np.where(broken, np.inf, lo), np.where(broken, -np.inf, hi)


def u_range(rows: Rows, x: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The interval of u with ``a u + b x <= c`` for every row with a != 0, at x: the rows
    with a > 0 bound it above, their mirrors below (the rows free of u are not looked at).

    Parameters
    ----------
    rows : Rows, arrays of shape (..., 2, H)
    x : array, shape (...,), or a number

    Returns
    -------
    lo, hi : array, shape (...,) — ``-inf`` / ``inf`` where no row bounds that side.
    """
    rest = rows.c - rows.b * np.asarray(x, dtype=float)[..., None, None]
    up, down = rows.a[..., 0, :] > 0, rows.a[..., 1, :] < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        return (
            np.max(rest[..., 1, :] / rows.a[..., 1, :], axis=-1, where=down, initial=-np.inf),
            np.min(rest[..., 0, :] / rows.a[..., 0, :], axis=-1, where=up, initial=np.inf),
        )


def wrench_facets(
    gens: np.ndarray, f_min: np.ndarray, f_max: np.ndarray, block: int = FACET_BLOCK
) -> Facets:
    """:func:`cablecap.sets.facets` of W at n poses, ``gens (n, d, m)``, in padded blocks
    of ``block`` poses: one compiled size for every grid (a new n would otherwise compile
    the facet kernel again, ~1 s on the spatial robot)."""
    n = gens.shape[0]
    parts = []
    for start in range(0, n, block):
        index = np.resize(np.arange(start, min(start + block, n)), block)
        parts.append(facets(gens[index], f_min[index], f_max[index]))
    size = [min(block, n - start) for start in range(0, n, block)]
    return Facets(
        *(
            np.concatenate([getattr(p, f)[:k] for p, k in zip(parts, size, strict=True)])
            for f in ("normals", "offsets", "valid")
        )
    )


def point_rows(hrep: Facets, wa: np.ndarray, wb: np.ndarray, wc: np.ndarray) -> Rows:
    """Facet k of W at point i as ``a u + b x <= c``: ``(n . a_i) u + (n . b_i) x <=
    h - n . c_i``, mirrored pairs from the layout of :class:`cablecap.sets.Facets` (cross
    normals, their negatives, null directions, their negatives). Rows that are not facets
    read ``0 u + 0 x <= FREE``.

    Parameters
    ----------
    hrep : Facets with arrays (n, F, d), (n, F), (n, F).
    wa, wb, wc : array, shape (n, d) — the needed wrench ``w = wa u + wb x + wc``.

    Returns
    -------
    Rows, arrays of shape (n, 2, H), H = F / 2.
    """
    xp = _xp(hrep.normals, wa, wb, wc)
    f, d = hrep.normals.shape[-2:]
    cross = (f - 2 * d) // 2
    plus = np.r_[0:cross, 2 * cross : 2 * cross + d]
    minus = np.r_[cross : 2 * cross, 2 * cross + d : f]
    order = np.stack([plus, minus])  # (2, H)
    normals = xp.where(hrep.valid[..., None], hrep.normals, 0.0)[:, order]
    valid = hrep.valid[:, order]
    a = xp.einsum("nkhd,nd->nkh", normals, wa)
    b = xp.einsum("nkhd,nd->nkh", normals, wb)
    c = xp.where(valid, hrep.offsets[:, order] - xp.einsum("nkhd,nd->nkh", normals, wc), FREE)
    return mirrored(a, b, c)
