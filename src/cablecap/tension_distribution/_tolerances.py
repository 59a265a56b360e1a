"""What counts as within bounds, as produced, as a dependent face or a rank-deficient pose,
and how much enumeration may hold."""

from __future__ import annotations

#: A force within this fraction of the pose's largest bound outside its range still counts
#: as within (rounding); it is then clipped onto the bound.
BOUND_RTOL = 1e-9

#: The wrench must be produced to this fraction of its scale (||w|| plus the largest wrench
#: a cable at its largest bound can give), or the pose is infeasible.
WRENCH_RTOL = 1e-9

#: A face whose fixed forces' null-space Gram matrix P[S, S] has a determinant below this
#: is dependent (its eigenvalues lie in [0, 1], so the determinant bounds the smallest):
#: another subset of the same face gives its point.
GRAM_DET_MIN = 1e-12

#: A pose whose QR factor R of A^T has a diagonal entry below this fraction of its largest
#: may be (nearly) rank-deficient: its f0 and null space come from an SVD instead.
QR_RANK_RTOL = 1e-8

#: The most QP or LP candidates per pose that enumeration takes, sum over k <= m - d of
#: C(m, k) 2^k for the QP: the spatial paper robot needs 15, 6 DoF on 8 cables (CASPR's
#: 2S) 129, on 9 cables 835, on 10 cables 4,521 (past it: HiGHS per pose).
MAX_CANDIDATES = 4096

#: Candidate forces held in memory at once (floats), chunking the poses.
CHUNK_FLOATS = 1 << 22

#: The closed forms are solved in the compiled kernel through the normal equations,
#: ``A A^T y = b`` (scaled to a unit diagonal, see :func:`normal_equations`), which lose
#: cond(A A^T) eps to rounding where the QR of :func:`least_norm` loses cond(A) eps. A
#: pose whose scaled A A^T may have a condition number above this (so its forces may be
#: off by more than about 1e-10 relative) is solved again by that QR, or its SVD.
NORMAL_COND_MAX = 1e6
