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

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp

#: One per-pose scalar: an array over the batch, or a trace-time constant.
type Scalar = jax.Array | float
type Vec = list[Scalar]
type Mat = list[list[Scalar]]


def const(x: object) -> Scalar:
    """A robot's number as an entry: a Python ``float`` (folded while tracing) unless it is
    already a JAX array, as a design parameter traced for its gradient is
    (:mod:`cablecap.design`)."""
    return x if isinstance(x, jax.Array) else float(x)  # type: ignore[arg-type]


def is_zero(x: Scalar) -> bool:
    """Whether ``x`` is the trace-time constant 0 (an entry known to vanish at every pose)."""
    return isinstance(x, float) and x == 0.0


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
    """Entries stacked on a new leading axis: shape ``(len(entries), *like.shape)`` (also
    for none: a robot without cables has ``(0, *like.shape)`` cable arrays)."""
    if not entries:
        return jnp.zeros((0, *like.shape), like.dtype)
    return jnp.stack([as_array(e, like) for e in entries])


def stack_mat(a: Sequence[Sequence[Scalar]], like: jax.Array) -> jax.Array:
    """A nested-list matrix as one array: shape ``(rows, cols, *like.shape)``."""
    return jnp.stack([stack(row, like) for row in a])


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


def forward_solve(low: Mat, b: Sequence[Scalar]) -> Vec:
    """``y`` with ``low y = b`` (``low`` lower triangular): forward substitution."""
    y: Vec = [0.0] * len(low)
    for i in range(len(low)):
        y[i] = div(sub(b[i], total([mul(low[i][k], y[k]) for k in range(i)])), low[i][i])
    return y


def cho_solve(low: Mat, b: Sequence[Scalar]) -> Vec:
    """``x`` with ``(low low^T) x = b``: forward then back substitution."""
    n = len(low)
    y = forward_solve(low, b)
    x: Vec = [0.0] * n
    for i in reversed(range(n)):
        x[i] = div(sub(y[i], total([mul(low[k][i], x[k]) for k in range(i + 1, n)])), low[i][i])
    return x


def cho_inverse(low: Mat) -> Mat:
    """``(low low^T)^-1``, symmetric, column by column."""
    n = len(low)
    cols = [cho_solve(low, [1.0 if i == j else 0.0 for i in range(n)]) for j in range(n)]
    return transpose(cols)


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


#: Bisection steps of :func:`spectral_radius`. The bracket starts at [0, G], G the
#: Gershgorin bound of the tridiagonal matrix (at most 3 entries a row, so G <= sqrt(3)
#: times the radius), and ends G 2^-54 wide: within 1e-16 of the radius.
BISECTION_STEPS = 54


def spectral_radius(a: Mat) -> jax.Array:
    """``max |eigenvalue|`` of a symmetric nested-list matrix (n x n, entries over the
    batch): in closed form for n <= 2, else Householder tridiagonalization, then bisection
    on Sturm counts, a fixed :data:`BISECTION_STEPS` in a ``fori_loop``: no LAPACK call,
    and a pose's result does not depend on which poses share its call. Measured 4.6x
    faster than cyclic Jacobi sweeps on the 6x6 matrices of kappa (eq. 22), which need only
    the extreme eigenvalue."""
    like = next(e for row in a for e in row if not isinstance(e, float))
    # A coordinate whose row and column are structural zeros (kappa's P_i along a
    # translation, on which M does not depend) adds the eigenvalue 0 only: dropped.
    # (Only the lower triangle is read, here as below.)
    live = [
        i for i in range(len(a)) if any(not is_zero(a[max(i, j)][min(i, j)]) for j in range(len(a)))
    ]
    a = [[a[max(i, j)][min(i, j)] for j in live] for i in live]
    n = len(a)
    if n == 0:
        return jnp.zeros_like(like)
    if n == 1:
        return jnp.abs(as_array(a[0][0], like))
    # Scaled to entries of at most 1 first: the squares below neither underflow nor overflow.
    scale = functools.reduce(
        jnp.maximum, [jnp.abs(as_array(a[i][j], like)) for i in range(n) for j in range(i + 1)]
    )
    inverse = 1.0 / jnp.where(scale > 0, scale, 1.0)
    t = [[mul(a[max(i, j)][min(i, j)], inverse) for j in range(n)] for i in range(n)]
    if n == 2:  # eigenvalues mean +- spread: the radius |mean| + spread, both nonnegative
        mean, half = mul(0.5, add(t[0][0], t[1][1])), mul(0.5, sub(t[0][0], t[1][1]))
        spread = jnp.sqrt(as_array(add(mul(half, half), mul(t[1][0], t[1][0])), like))
        return (jnp.abs(as_array(mean, like)) + spread) * scale
    # Householder tridiagonalization: reflect column k below its subdiagonal onto e_{k+1}.
    for k in range(n - 2):
        col = [t[r][k] for r in range(k + 1, n)]
        size = jnp.sqrt(as_array(dot(col, col), like))
        alpha = -jnp.where(as_array(col[0], like) >= 0, 1.0, -1.0) * size
        v = [sub(col[0], alpha), *col[1:]]
        norm2 = dot(v, v)
        beta = jnp.where(norm2 > 0, 2.0 / jnp.where(norm2 > 0, norm2, 1.0), 0.0)
        rows = range(k + 1, n)
        # A <- H A H on the trailing block: p = beta A v, w = p - (beta/2)(p.v) v,
        # A <- A - v w^T - w v^T.
        p = [mul(beta, dot([t[r][c] for c in rows], v)) for r in rows]
        half = mul(mul(0.5, beta), dot(p, v))
        w = [sub(pi, mul(half, vi)) for pi, vi in zip(p, v, strict=True)]
        w, v = barrier((w, v))
        for i, r in enumerate(rows):
            for j, c in enumerate(rows):
                t[r][c] = sub(t[r][c], add(mul(v[i], w[j]), mul(w[i], v[j])))
        t[k + 1][k] = t[k][k + 1] = alpha
        for r in range(k + 2, n):
            t[r][k] = t[k][r] = 0.0
        t = barrier(t)
    diag = [as_array(t[i][i], like) for i in range(n)]
    off2 = [as_array(mul(t[i + 1][i], t[i + 1][i]), like) for i in range(n - 1)]
    offs = [jnp.sqrt(e) for e in off2]
    bound = functools.reduce(
        jnp.maximum,
        [
            jnp.abs(diag[i]) + (offs[i - 1] if i > 0 else 0.0) + (offs[i] if i < n - 1 else 0.0)
            for i in range(n)
        ],
    )
    # Scaled by the Gershgorin bound: every eigenvalue in [-1, 1], whatever the units.
    unit = 1.0 / jnp.where(bound > 0, bound, 1.0)
    diag = [x * unit for x in diag]
    off2 = [x * unit * unit for x in off2]

    def above(x: jax.Array) -> jax.Array:
        """How many eigenvalues of the tridiagonal matrix exceed x: sign changes along the
        Sturm sequence p_i(x) = det(x I - T_i), without divisions (|p_i| <= 2.5^i here)."""
        prev, cur = jnp.ones_like(x), x - diag[0]
        count = (cur < 0).astype(jnp.int32)
        for i in range(1, n):
            prev, cur = cur, (x - diag[i]) * cur - off2[i - 1] * prev
            count = count + ((cur < 0) != (prev < 0))
        return count

    def halve(_: int, bracket: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        # Eigenvalues outside [-mid, mid]: those above mid plus those below -mid.
        outside = above(mid) + (n - above(-mid))
        return jnp.where(outside > 0, mid, lo), jnp.where(outside > 0, hi, mid)

    start = (jnp.zeros_like(bound), jnp.ones_like(bound))
    lo, hi = jax.lax.fori_loop(0, BISECTION_STEPS, halve, start)
    return 0.5 * (lo + hi) * bound * scale
