"""Structure-of-arrays scalars: the building blocks of cablecap's batch-last kernels.

Every per-pose scalar of a kernel is one array over the batch of poses (shape ``(B,)``, or
any shape, as long as all entries of one computation share it), and every small matrix
(a rotation, a mass matrix, a zonotope's generators) is a nested Python list of such
entries. Loops over joints, cables, rows and columns run in Python while tracing, so XLA
sees one flat program of elementwise operations on whole batches, which it vectorizes on
the CPU; the batch-first alternative (vmapped 3x3 and 6x7 matrix ops) runs op by op.

An entry may also be a Python ``float``: a constant known while tracing (a structural 0 or
1 of a rotation, a link's offset). Products and sums with constants are folded here, so an
entry that is zero for every pose costs nothing, in the kernel or in its derivatives.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp

#: One per-pose scalar: an array over the batch, or a trace-time constant.
type Scalar = jax.Array | float
type Vec = list[Scalar]
type Mat = list[list[Scalar]]


def mul(a: Scalar, b: Scalar) -> Scalar:
    """``a * b``, folding the constants 0 and 1."""
    if isinstance(a, float):
        if a == 0.0 or (isinstance(b, float) and b == 0.0):
            return 0.0
        if a == 1.0:
            return b
        if isinstance(b, float):
            return a * b
    elif isinstance(b, float):
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
    return a * b


def add(a: Scalar, b: Scalar) -> Scalar:
    """``a + b``, folding the constant 0."""
    if isinstance(a, float) and a == 0.0:
        return b
    if isinstance(b, float) and b == 0.0:
        return a
    return a + b


def sub(a: Scalar, b: Scalar) -> Scalar:
    """``a - b``, folding the constant 0."""
    if isinstance(b, float) and b == 0.0:
        return a
    return add(a, neg(b))


def neg(a: Scalar) -> Scalar:
    return -a if not isinstance(a, float) or a != 0.0 else 0.0


def div(a: Scalar, b: Scalar) -> Scalar:
    """``a / b``, folding a constant 0 numerator."""
    if isinstance(a, float) and a == 0.0:
        return 0.0
    return a / b


def total(terms: Sequence[Scalar]) -> Scalar:
    """The sum of ``terms`` (0.0 for none)."""
    out: Scalar = 0.0
    for t in terms:
        out = add(out, t)
    return out


def dot(x: Sequence[Scalar], y: Sequence[Scalar]) -> Scalar:
    return total([mul(a, b) for a, b in zip(x, y, strict=True)])


def matmul(a: Mat, b: Mat) -> Mat:
    """``a @ b`` for nested-list matrices."""
    cols = list(zip(*b, strict=True))
    return [[dot(row, col) for col in cols] for row in a]


def apply(a: Mat, v: Sequence[Scalar]) -> Vec:
    """``a @ v``."""
    return [dot(row, v) for row in a]


def transpose(a: Mat) -> Mat:
    return [list(col) for col in zip(*a, strict=True)]


def identity(n: int) -> Mat:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def as_array(x: Scalar, like: jax.Array) -> jax.Array:
    """An entry as an array of ``like``'s shape and dtype (constants broadcast)."""
    return jnp.broadcast_to(jnp.asarray(x, dtype=like.dtype), like.shape)


def stack(entries: Sequence[Scalar], like: jax.Array) -> jax.Array:
    """Entries stacked on a new leading axis: shape ``(len(entries), *like.shape)``."""
    return jnp.stack([as_array(e, like) for e in entries])


def cholesky(a: Mat) -> Mat:
    """Lower Cholesky factor of a symmetric positive definite nested-list matrix (only its
    lower triangle is read), unrolled: no LAPACK call, every step elementwise over the
    batch. A matrix that is not positive definite gives NaN entries."""
    n = len(a)
    low: Mat = [[0.0] * n for _ in range(n)]
    for j in range(n):
        pivot = sub(a[j][j], total([mul(low[j][k], low[j][k]) for k in range(j)]))
        root = jnp.sqrt(pivot)
        low[j][j] = root
        for i in range(j + 1, n):
            off = sub(a[i][j], total([mul(low[i][k], low[j][k]) for k in range(j)]))
            low[i][j] = div(off, root)
    return low


def cho_solve(low: Mat, b: Sequence[Scalar]) -> Vec:
    """``x`` with ``(low low^T) x = b``: forward then back substitution."""
    n = len(low)
    y: Vec = [0.0] * n
    for i in range(n):
        y[i] = div(sub(b[i], total([mul(low[i][k], y[k]) for k in range(i)])), low[i][i])
    x: Vec = [0.0] * n
    for i in reversed(range(n)):
        x[i] = div(sub(y[i], total([mul(low[k][i], x[k]) for k in range(i + 1, n)])), low[i][i])
    return x


def cho_inverse(low: Mat) -> Mat:
    """``(low low^T)^-1``, symmetric, column by column."""
    n = len(low)
    cols = [cho_solve(low, [1.0 if i == j else 0.0 for i in range(n)]) for j in range(n)]
    return transpose(cols)


def jacobi_sweeps(n: int) -> int:
    """Sweeps after which cyclic Jacobi has converged to rounding for n x n matrices.

    A 2 x 2 matrix is diagonal after its one rotation. Convergence is quadratic once the
    off-diagonal part is small; measured against ``eigvalsh`` (random and clustered
    spectra, 20,000 matrices each), the largest |eigenvalue| was within 3e-15 relative
    after 4 sweeps for n = 3 and after 6 for n = 6 and n = 9: one more is kept as margin.
    """
    if n <= 2:
        return 1
    return 5 if n <= 4 else 7 if n <= 10 else 10


def symmetric_eigenvalues(a: Mat, sweeps: int | None = None) -> Vec:
    """Eigenvalues (unordered) of a symmetric nested-list matrix by cyclic Jacobi rotations,
    ``sweeps`` passes over every off-diagonal pair (default :func:`jacobi_sweeps`), in a
    ``fori_loop``: no LAPACK call (jaxlib's batched LAPACK kernels have deadlocked under
    threads), every rotation elementwise over the batch. A fixed number of sweeps, not a
    convergence test over the batch, so that a pose's result never depends on which poses
    share its call.

    One sweep is unrolled inside the loop: the fastest form measured (one rotation per
    loop step on a dense array, with its rows picked dynamically, compiled in 0.7 s
    instead of 11 s at n = 9 but ran 7x slower), at a compile time growing as n^4."""
    n = len(a)
    if n == 1:
        return [a[0][0]]
    if sweeps is None:
        sweeps = jacobi_sweeps(n)
    like = next(e for row in a for e in row if not isinstance(e, float))
    pairs = [(p, q) for p in range(n) for q in range(p + 1, n)]
    start = tuple(as_array(a[max(i, j)][min(i, j)], like) for i in range(n) for j in range(i + 1))

    def index(i: int, j: int) -> int:
        i, j = max(i, j), min(i, j)
        return i * (i + 1) // 2 + j

    def sweep(_: int, lower: tuple[jax.Array, ...]) -> tuple[jax.Array, ...]:
        m = list(lower)
        for p, q in pairs:
            apq = m[index(p, q)]
            zero = apq == 0.0
            theta = (m[index(q, q)] - m[index(p, p)]) / jnp.where(zero, 1.0, 2.0 * apq)
            t = jnp.where(theta >= 0.0, 1.0, -1.0) / (jnp.abs(theta) + jnp.sqrt(theta**2 + 1.0))
            t = jnp.where(zero, 0.0, t)
            c = 1.0 / jnp.sqrt(t * t + 1.0)
            sn = t * c
            for r in range(n):
                if r in (p, q):
                    continue
                arp, arq = m[index(r, p)], m[index(r, q)]
                m[index(r, p)] = c * arp - sn * arq
                m[index(r, q)] = sn * arp + c * arq
            m[index(p, p)] = m[index(p, p)] - t * apq
            m[index(q, q)] = m[index(q, q)] + t * apq
            m[index(p, q)] = jnp.zeros_like(apq)
        return tuple(m)

    out = jax.lax.fori_loop(0, sweeps, sweep, start)
    return [out[index(i, i)] for i in range(n)]


def barrier[T](tree: T) -> T:
    """Materialize every array entry of ``tree`` (constants pass through).

    XLA fuses elementwise chains greedily and, where one value feeds several consumers,
    recomputes it inside each: across an unrolled factorization that multiplies the work
    (measured 5-10x on the CPU). A barrier between stages keeps each stage's fusion local.
    """
    leaves, tree_def = jax.tree.flatten(tree)
    arrays = [i for i, x in enumerate(leaves) if not isinstance(x, float)]
    kept = jax.lax.optimization_barrier([leaves[i] for i in arrays])
    for i, x in zip(arrays, kept, strict=True):
        leaves[i] = x
    out: T = jax.tree.unflatten(tree_def, leaves)
    return out
