"""The checked analysis functions, batch-first: facets, signed distance, distance,
support and containment, validated, in float64, returning numpy arrays."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from cablecap._errors import InputError, SolverError
from cablecap._jax import float64

from ._directions import FacetArrays, support_kernel
from ._kernels import facet_directions, facets_kernel, signed_distance_kernel
from ._zonotope import DEFAULT_RTOL, DEFAULT_TOL, Facets, flat_facets

facets_jit = jax.jit(facets_kernel)


def checked_facets(
    gens: np.ndarray, low: np.ndarray, high: np.ndarray, mid: np.ndarray, rtol: float
) -> FacetArrays:
    """:func:`facets_kernel` of validated arrays, with the fast :func:`facet_directions`."""
    directions = facet_directions(jnp.asarray(gens * (high - low)[..., None, :]), rtol)
    return facets_jit(gens, low, high, mid, rtol=rtol, directions=directions)


_signed_distance_jit = jax.jit(signed_distance_kernel)
_support_jit = jax.jit(support_kernel)


# ---------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------


def finite_array(name: str, value: Any, min_ndim: int) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be a real array: {err}") from err
    if array.ndim < min_ndim:
        raise InputError(f"{name} must have at least {min_ndim} axes, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} contains NaN or infinite entries")
    return array


def batch_shape(**arrays: tuple[int, ...]) -> tuple[int, ...]:
    try:
        return tuple(np.broadcast_shapes(*arrays.values()))
    except ValueError as err:
        listed = ", ".join(f"{name} {shape}" for name, shape in arrays.items())
        raise InputError(f"batch axes do not broadcast: {listed}") from err


def checked_zonotope(
    generators: Any, lower: Any, upper: Any, center: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Checked float64 arrays ``(G, lower, upper, center)`` and their common batch shape."""
    gens = finite_array("generators", generators, 2)
    d, m = gens.shape[-2:]
    if d == 0:
        raise InputError("generators must have at least one row (dimension d >= 1)")
    low = finite_array("lower", lower, 1)
    high = finite_array("upper", upper, 1)
    for name, bound in (("lower", low), ("upper", high)):
        if bound.shape[-1] != m:
            raise InputError(
                f"{name} has shape {bound.shape}, expected (..., {m}) for generators of shape "
                f"{gens.shape}"
            )
    mid = np.zeros(d) if center is None else finite_array("center", center, 1)
    if mid.shape[-1] != d:
        raise InputError(
            f"center has shape {mid.shape}, expected (..., {d}) for generators of shape "
            f"{gens.shape}"
        )
    batch = batch_shape(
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


def checked_points(name: str, points: Any, d: int) -> np.ndarray:
    array = finite_array(name, points, 2)
    if array.shape[-1] != d:
        raise InputError(f"{name} has shape {array.shape}, expected (..., P, {d})")
    return array


def zonotope_radius(
    gens: np.ndarray, low: np.ndarray, high: np.ndarray, mid: np.ndarray
) -> np.ndarray:
    """Bound on ``|z|`` over the zonotope, shape ``(...)``: the scale rounding errors live at."""
    reach = norm(gens, axis=-2) * np.maximum(np.abs(low), np.abs(high))
    return norm(mid, axis=-1) + reach.sum(axis=-1)


def norm(x: np.ndarray, axis: int) -> np.ndarray:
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
    gens, low, high, mid, _ = checked_zonotope(generators, lower, upper, center)
    normals, offsets, valid = checked_facets(gens, low, high, mid, rtol)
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
    pts = checked_points("points", points, d)
    batch_shape(facets=facets.offsets.shape[:-1], points=pts.shape[:-2])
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
    gens, low, high, mid, batch = checked_zonotope(generators, lower, upper, center)
    dirs = checked_points("directions", directions, gens.shape[-2])
    batch_shape(zonotope=batch, directions=dirs.shape[:-2])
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
    gens, low, high, mid, batch = checked_zonotope(generators, lower, upper, center)
    d = gens.shape[-2]
    pts = checked_points("points", points, d)
    batch = batch_shape(zonotope=batch, points=pts.shape[:-2])
    normals, offsets, valid = checked_facets(gens, low, high, mid, rtol)
    distance = np.asarray(_signed_distance_jit(normals, offsets, valid, pts))
    radius = zonotope_radius(gens, low, high, mid)
    inside = distance >= -tol * radius[..., None]
    flat = np.broadcast_to(flat_facets(valid, d), batch)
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
    radius = float(zonotope_radius(gens, low, high, mid))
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
