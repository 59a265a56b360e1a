"""All maximal minors of small matrices by Laplace expansion over compound matrices.

The facet normals of a zonotope are generalized cross products: every component is a
(d-1) x (d-1) minor of the generator matrix. ``jnp.linalg.det`` would factorize each of
those matrices with a pivoted LU, which XLA runs slowly on batches of tiny matrices.
Instead, the k x k minors for every row subset and column subset are built from the
(k-1) x (k-1) ones (expansion along the first row of each subset), with static index
tables: only gathers, products and sums, which vectorize over any batch. For d = 6 and
m = 7 that is C(13, 6) = 1716 minors a pose. Exact polynomial evaluation, no pivoting:
the callers feed unit-length columns, so the terms stay of order one.
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


@functools.cache
def _tables(
    n_rows: int, n_cols: int, k: int
) -> tuple[list[tuple[int, ...]], list[tuple[int, ...]], list[Step]]:
    """Index tables to expand every k x k minor along the first row of its row subset.

    Returns the row subsets, column subsets (itertools.combinations order) and, per
    expansion position j < k: (first row, column j, index of the row rest among the
    (k-1)-row subsets, index of the columns without j among the (k-1)-column subsets, sign).
    """
    rows = list(itertools.combinations(range(n_rows), k))
    cols = list(itertools.combinations(range(n_cols), k))
    prev_rows = {r: i for i, r in enumerate(itertools.combinations(range(n_rows), k - 1))}
    prev_cols = {c: i for i, c in enumerate(itertools.combinations(range(n_cols), k - 1))}
    steps: list[Step] = []
    for j in range(k):
        first = np.array([r[0] for r in rows], dtype=np.intp)
        rest = np.array([prev_rows[r[1:]] for r in rows], dtype=np.intp)
        col = np.array([c[j] for c in cols], dtype=np.intp)
        others = np.array([prev_cols[c[:j] + c[j + 1 :]] for c in cols], dtype=np.intp)
        steps.append((first, col, rest, others, 1.0 if j % 2 == 0 else -1.0))
    return rows, cols, steps


def maximal_minors(a: jax.Array, k: int) -> jax.Array:
    """Every k x k minor of ``a``.

    Parameters
    ----------
    a : array, shape (..., n, p)
    k : minor size, 1 <= k <= min(n, p).

    Returns
    -------
    array, shape (..., C(n, k), C(p, k)): entry [r, c] is ``det(a[rows_r][:, cols_c])`` with row
    and column subsets in ``itertools.combinations`` order.
    """
    n, p = a.shape[-2:]
    batch = a.shape[:-2]
    # Batch axes last: every gather below then picks whole contiguous rows of poses
    # (measured ~1.7x faster on CPU than gathering inside each pose's small matrix).
    z = jnp.moveaxis(a.reshape(-1, n, p), 0, -1)  # (n, p, B)
    minors = z  # the 1 x 1 minors, rows and columns in combinations order already
    for size in range(2, k + 1):
        rows, cols, steps = _tables(n, p, size)
        total = jnp.zeros((len(rows), len(cols), z.shape[-1]), dtype=a.dtype)
        for first, col, rest, others, sign in steps:
            lead = z[first[:, None], col[None, :]]
            sub = minors[rest[:, None], others[None, :]]
            total = total + sign * lead * sub
        # Without the barrier XLA fuses all levels into the consumer and recomputes the
        # smaller minors per output element (measured 3-4x slower on CPU).
        minors = jax.lax.optimization_barrier(total)
    return jnp.moveaxis(minors, -1, 0).reshape(*batch, *minors.shape[:2])
