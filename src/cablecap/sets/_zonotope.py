"""What every part of the zonotope package shares: the tolerances, the H-representation
(:class:`Facets`) and the static subsets of generators."""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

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
    the rows are basis-free (:func:`canonical_null`): the null-space projector's columns,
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
        return flat_facets(self.valid, self.normals.shape[-1])


def flat_facets(valid: Any, d: int) -> np.ndarray:
    """A set is flat when one of its null-direction rows (the last ``d``) is valid."""
    return np.asarray(np.asarray(valid)[..., -d:].any(axis=-1))


# ---------------------------------------------------------------------------------------------
# Kernels (jnp in, jnp out; shapes are static so they jit and vmap)
# ---------------------------------------------------------------------------------------------


@functools.cache
def generator_subsets(m: int, k: int) -> np.ndarray:
    """All k-subsets of ``range(m)`` as a static index array, shape ``(C(m, k), k)``."""
    combos = list(itertools.combinations(range(m), k))
    return np.array(combos, dtype=np.intp).reshape(len(combos), k)
