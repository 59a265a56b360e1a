"""The paper's metrics, as small functions of the dynamics and the zonotope geometry.

- capacity margin s(q) (eq. 5) of the available wrench set W_a (eq. 3);
- available acceleration set A_a(q, qdot) (eq. 7) and the ACM rho(q, qdot) (eq. 8), with
  the contraction for a bounded external wrench (footnote b);
- SEACM varrho(q) = rho(q, 0) with A_d = {0} (eq. 9), capability radius (eq. 15);
- Coriolis bound kappa(q) (eq. 22) and the speed bound sqrt(SEACM / kappa) (eq. 14);
- wrench closure and static equilibrium.

Every public function takes q of shape (..., d) and returns arrays of shape (...,).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import sets
from ._batch import batched, check_q
from ._errors import InputError
from ._jax import float64
from .dynamics import (
    cable_jacobian_single,
    christoffel_single,
    force_bounds_single,
    gravity_single,
    mass_matrix_single,
)
from .model import Robot

Array = jax.Array

#: |SEACM| below this fraction of the set's size (sum of generator extents) is a point on a
#: facet: rounding, not capability.
ON_FACET_RTOL = 1e-12

#: Relative tolerance of the wrench-closure test (the origin strictly inside).
WCW_RTOL = 1e-9

METRICS = ("seacm", "kappa", "speed_bound", "wcw", "sw", "pcw")


def _accel_set(
    robot: Robot, q: Array, qdot: Array | None
) -> tuple[Array, Array, Array, Array, Array]:
    """A_a(q, qdot) (eq. 7) as generators ``(d, m)``, bounds ``(m,)``, ``(m,)``, centre ``(d,)``;
    also M^-1 ``(d, d)``. Generators are the columns of -M^-1 L^T, the centre -M^-1 (C + G)."""
    m_inv = jnp.linalg.inv(mass_matrix_single(robot, q))
    lt = cable_jacobian_single(robot, q).T
    rhs = gravity_single(robot, q)
    if qdot is not None:
        n = christoffel_single(robot, q)
        rhs = rhs + jnp.einsum("j,ijk,k->i", qdot, n, qdot)
    lo, hi = force_bounds_single(robot, q)
    return -m_inv @ lt, lo, hi, -m_inv @ rhs, m_inv


def _contracted_distance(
    gens: Array, lo: Array, hi: Array, centre: Array, points: Array, m_inv: Array, w_ext: float
) -> Array:
    """min over facets of the signed distance of ``points (P, d)`` to A_a shrunk by
    M^-1 B(w_ext): footnote b. The support of M^-1 B(w) along n is w ||M^-1 n||."""
    normals, offsets, valid = sets._facets(gens, lo, hi, centre)
    if w_ext:
        offsets = offsets - w_ext * jnp.linalg.norm(normals @ m_inv, axis=-1)
    dist = jnp.min(sets._signed_distance(normals, offsets, valid, points), axis=-1)
    return _nan_if_undefined(gens, dist)


def _nan_if_undefined(gens: Array, value: Array) -> Array:
    """NaN where a generator is NaN (a zero-length cable has no direction): the set is
    undefined there, and the facet kernel would otherwise see no valid facet."""
    return jnp.where(jnp.any(jnp.isnan(gens)), jnp.nan, value)


def _seacm_single(robot: Robot, q: Array, w_ext: float = 0.0) -> Array:
    """SEACM (eq. 9): signed distance from a = 0 to the facets of A_a(q, 0)."""
    gens, lo, hi, centre, m_inv = _accel_set(robot, q, None)
    zero = jnp.zeros((1, robot.dof), dtype=q.dtype)
    return _contracted_distance(gens, lo, hi, centre, zero, m_inv, w_ext)


def _acm_single(robot: Robot, q: Array, qdot: Array, desired: Array, w_ext: float = 0.0) -> Array:
    """ACM (eq. 8): min over desired vertices ``(P, d)`` and facets of A_a(q, qdot)."""
    gens, lo, hi, centre, m_inv = _accel_set(robot, q, qdot)
    return _contracted_distance(gens, lo, hi, centre, desired, m_inv, w_ext)


def _kappa_single(robot: Robot, q: Array) -> Array:
    """kappa (eq. 22) = sqrt(sum_i sigma_max(P_i)^2), P_i = sum_j (M^-1)_ij N_j. Each P_i is
    symmetric (so is each N_j), hence sigma_max is its largest |eigenvalue|."""
    m_inv = jnp.linalg.inv(mass_matrix_single(robot, q))
    p = jnp.einsum("ij,jab->iab", m_inv, christoffel_single(robot, q))
    sig = jnp.max(jnp.abs(jnp.linalg.eigvalsh(p)), axis=-1)
    return jnp.sqrt(jnp.sum(sig**2))


def _wrench_closure(gens: Array, normals: Array, valid: Array) -> Array:
    """Columns of ``gens`` positively span R^d  <=>  the origin is interior to the zonotope
    {gens f : 0 <= f <= 1} (a small ball around 0 then lies in the cone they generate).

    Positive spanning is invariant under the invertible map M^-1, so the acceleration-set
    generators -M^-1 L^T serve as well as -L^T, and the facet normals of A_a (which depend
    only on the generators' directions) are reused: only the offsets change.
    """
    zeros = jnp.zeros(gens.shape[-1], dtype=gens.dtype)
    offsets = sets._support(gens, zeros, zeros + 1.0, zeros[: gens.shape[0]], normals)
    margin = jnp.min(jnp.where(valid, offsets, jnp.inf))
    scale = jnp.max(jnp.linalg.norm(gens, axis=0))
    return _nan_if_undefined(gens, (margin > WCW_RTOL * scale).astype(gens.dtype))


def _set_inputs_single(robot: Robot, q: Array) -> dict[str, Array]:
    """A_a(q, 0) at one pose, for the batch-first steps below."""
    gens, lo, hi, centre, _ = _accel_set(robot, q, None)
    return {"gens": gens, "lo": lo, "hi": hi, "centre": centre}


def _add_directions(a: dict[str, Any]) -> dict[str, Any]:
    """Batch-first step 2: the facet directions of A_a, the dominant cost, in calls of their
    own (the pivoted kernel, with the general one for the sets it does not trust)."""
    extents = a["gens"] * (a["hi"] - a["lo"])[..., None, :]
    return {**a, "directions": sets.facet_directions(extents)}


@jax.jit
def _set_metrics(a: dict[str, Any]) -> dict[str, Array]:
    """Batch-first step 3: SEACM and wrench closure from one set of facets of A_a(q, 0)."""
    gens = a["gens"]
    normals, offsets, valid = sets._facets(
        gens, a["lo"], a["hi"], a["centre"], directions=a["directions"]
    )
    zero = jnp.zeros((*gens.shape[:-2], 1, gens.shape[-2]), dtype=gens.dtype)
    # eq. (9): SEACM = signed distance from a = 0 to the facets of A_a(q, 0).
    seacm = sets._signed_distance(normals, offsets, valid, zero)[..., 0]
    # The origin exactly on a facet (e.g. a = 0 at a corner, f = f_min and no gravity) comes
    # out as +-1e-16 from rounding; snap it to 0 so the pose is in the SW but not the PCW.
    scale = jnp.sum(jnp.linalg.norm(gens, axis=-2) * (a["hi"] - a["lo"]), axis=-1)
    seacm = jnp.where(jnp.abs(seacm) <= ON_FACET_RTOL * scale, 0.0, seacm)
    undefined = jnp.any(jnp.isnan(gens), axis=(-2, -1))
    return {
        "seacm": jnp.where(undefined, jnp.nan, seacm),
        "wcw": jax.vmap(_wrench_closure)(gens, normals, valid),
    }


@float64
def evaluate(
    robot: Robot,
    q: object,
    names: tuple[str, ...] = METRICS,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Several metrics at once at poses ``q (..., d)``: a dict of ``(...,)`` arrays.

    ``names`` from :data:`METRICS`. Conditions (sw, pcw, wcw) come back as float arrays
    with NaN where the pose could not be evaluated (e.g. a zero-length cable).
    ``progress`` is called with a number of poses done, per chunk and per kernel (a call
    needing both the set metrics and kappa reports every pose twice).
    """
    unknown = [n for n in names if n not in METRICS]
    if unknown:
        raise InputError(f"unknown metric(s) {unknown}; known: {', '.join(METRICS)}")
    qa = check_q(robot, q)
    out: dict[str, np.ndarray] = {}
    # Two compiled programs, not one: with jaxlib 0.10 on CPU a single program holding the
    # LAPACK calls of both (SVD in the facets, eigh in kappa) deadlocked for batches of a few
    # thousand poses; separately they run fine.
    if {"seacm", "speed_bound", "sw", "pcw", "wcw"} & set(names):
        out.update(
            batched(
                robot,
                _set_inputs_single,
                qa,
                chunk=chunk,
                progress=progress,
                post=(_add_directions, _set_metrics),
            )
        )
        undefined = np.isnan(out["seacm"])
        out["sw"] = np.where(undefined, np.nan, out["seacm"] >= 0.0)  # eq. (18)
        out["pcw"] = np.where(undefined, np.nan, out["seacm"] > 0.0)  # eq. (17)
    if {"kappa", "speed_bound"} & set(names):
        out["kappa"] = batched(robot, _kappa_single, qa, chunk=chunk, progress=progress)
    if "speed_bound" in names:
        # eq. (14): ||qdot|| < sqrt(SEACM / kappa); zero outside the PCW, inf without Coriolis.
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.sqrt(np.maximum(out["seacm"], 0.0) / out["kappa"])
        out["speed_bound"] = np.where(np.isnan(out["seacm"]), np.nan, bound)
    return {k: out[k] for k in names}


@float64
def seacm(robot: Robot, q: object, w_ext: float = 0.0) -> np.ndarray:
    """SEACM varrho(q) (eq. 9), rad/s^2 (or m/s^2): the radius of the largest ball of
    accelerations about 0 inside A_a(q, 0). ``w_ext`` bounds an unknown external wrench
    (footnote b). q ``(..., d)`` -> ``(...,)``; NaN where a cable has zero length."""
    if not w_ext:
        return evaluate(robot, q, ("seacm",))["seacm"]
    qa = check_q(robot, q)
    return batched(robot, _seacm_single, qa, static=(float(w_ext),))


@float64
def kappa(robot: Robot, q: object) -> np.ndarray:
    """kappa(q) (eq. 22): ||M^-1 C(q, qdot)|| <= kappa ||qdot||^2. q ``(..., d)`` -> ``(...,)``."""
    return batched(robot, _kappa_single, check_q(robot, q))


@float64
def acm(
    robot: Robot, q: object, qdot: object, desired: object = None, w_ext: float = 0.0
) -> np.ndarray:
    """ACM rho(q, qdot) (eq. 8) for a desired acceleration set given by its vertices.

    Parameters
    ----------
    q, qdot : array, shape (..., d).
    desired : array, shape (P, d) or (..., P, d): vertices of A_d; default ``{0}``.
    w_ext : bound on an unknown external wrench (footnote b).
    """
    qa = check_q(robot, q)
    try:
        qd = np.broadcast_to(np.asarray(qdot, dtype=float), qa.shape)
    except (TypeError, ValueError):
        shape = np.shape(np.asarray(qdot, dtype=object))
        raise InputError(f"qdot: shape {shape} does not broadcast to q's {qa.shape}") from None
    qd = check_q(robot, qd, "qdot")
    verts = _vertices(robot, desired, qa.shape[:-1], "desired")
    return batched(robot, _acm_single, qa, qd, verts, static=(float(w_ext),))


def _capacity_single(robot: Robot, q: Array, wrenches: Array) -> Array:
    """Capacity margin (eq. 5): W_a = {-L^T f} (eq. 3) against desired wrench vertices."""
    lo, hi = force_bounds_single(robot, q)
    gens = -cable_jacobian_single(robot, q).T
    normals, offsets, valid = sets._facets(gens, lo, hi, jnp.zeros(robot.dof, dtype=q.dtype))
    return _nan_if_undefined(
        gens, jnp.min(sets._signed_distance(normals, offsets, valid, wrenches))
    )


@float64
def capacity_margin(robot: Robot, q: object, desired_wrenches: object) -> np.ndarray:
    """Capacity margin s(q) (eq. 5) of W_a(q) for desired wrench vertices ``(P, d)`` or
    ``(..., P, d)`` (N or N m). q ``(..., d)`` -> ``(...,)``; >= 0 iff W_d is inside W_a."""
    qa = check_q(robot, q)
    verts = _vertices(robot, desired_wrenches, qa.shape[:-1], "desired_wrenches")
    return batched(robot, _capacity_single, qa, verts)


def _wrench_feasible_single(robot: Robot, q: Array, wrenches: Array) -> Array:
    """Margin of eq. (4) at rest: can -L^T f balance gravity plus every desired external
    wrench vertex, i.e. is G(q) + W_d inside W_a(q)?"""
    return _capacity_single(robot, q, wrenches + gravity_single(robot, q)[None, :])


@float64
def wrench_feasibility(robot: Robot, q: object, desired_wrenches: object) -> np.ndarray:
    """Wrench-feasible workspace margin (eq. 4 with W_d offset by gravity): the capacity
    margin of G(q) + W_d in W_a(q), for external wrench vertices ``(P, d)``. >= 0 iff the
    robot can hold pose q at rest against every wrench of W_d (its convex hull)."""
    qa = check_q(robot, q)
    verts = _vertices(robot, desired_wrenches, qa.shape[:-1], "desired_wrenches")
    return batched(robot, _wrench_feasible_single, qa, verts)


@float64
def dynamic_margin(
    robot: Robot, q: object, desired_accelerations: object = None, speed: float = 0.0
) -> np.ndarray:
    """Dynamic-workspace margin: a lower bound on the ACM over every qdot with
    ||qdot|| <= ``speed`` and every desired acceleration vertex, by eq. (12):
    rho(q, qdot) >= rho(q, 0) - kappa(q) ||qdot||^2. >= 0 is sufficient for the pose to
    produce every acceleration of A_d at every such velocity."""
    if not (np.isfinite(speed) and speed >= 0):
        raise InputError(f"speed must be a non-negative number, got {speed}")
    zero = np.zeros(np.shape(np.asarray(q, dtype=float)))
    rho = acm(robot, q, zero, desired_accelerations)
    if speed == 0:
        return rho
    return rho - kappa(robot, q) * speed**2


@float64
def wrench_closure(robot: Robot, q: object) -> np.ndarray:
    """Whether the columns of -L^T positively span R^d (WCW condition), ``(...,)`` bool.
    Poses that cannot be evaluated (zero-length cable) are False."""
    out = evaluate(robot, q, ("wcw",))["wcw"]
    return np.nan_to_num(out, nan=0.0).astype(bool)


@float64
def static_equilibrium(robot: Robot, q: object) -> np.ndarray:
    """Whether the robot can hold pose q at rest within its force bounds: SEACM >= 0
    (eq. 18), equivalently G(q) in W_a(q). ``(...,)`` bool, False where not evaluable."""
    return np.nan_to_num(seacm(robot, q), nan=-1.0) >= 0.0


@float64
def speed_bound(robot: Robot, q: object) -> np.ndarray:
    """sqrt(SEACM / kappa) (eq. 14): below this joint speed the ACM stays >= 0."""
    return evaluate(robot, q, ("speed_bound",))["speed_bound"]


def capability_radius(seacm_value: np.ndarray) -> np.ndarray:
    """Radius of the capability hypersphere (eq. 15): the SEACM where positive, else 0."""
    return np.maximum(np.asarray(seacm_value, dtype=float), 0.0)


def box(half_widths: object, center: object = None) -> np.ndarray:
    """Vertices ``(2^d, d)`` of the box ``center +- half_widths``: a desired wrench or
    acceleration set given as a box (for :func:`wrench_feasibility`, :func:`acm`,
    :func:`dynamic_margin` and ``evaluate_grid``'s desired sets)."""
    h = np.atleast_1d(np.asarray(half_widths, dtype=float))
    c = np.zeros_like(h) if center is None else np.asarray(center, dtype=float)
    if h.ndim != 1 or c.shape != h.shape or not np.all(np.isfinite(h)) or np.any(h < 0):
        raise InputError(f"box: half-widths must be finite, >= 0 and match the centre, got {h}")
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * h.size, indexing="ij")).reshape(h.size, -1).T
    return c + signs * h


def _vertices(robot: Robot, v: object, batch: tuple[int, ...], name: str) -> np.ndarray:
    d = robot.dof
    arr = np.zeros((1, d)) if v is None else np.asarray(v, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim < 2 or arr.shape[-1] != d:
        raise InputError(f"{name}: vertices must have shape (P, {d}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: vertices are not finite")
    return np.broadcast_to(arr, (*batch, *arr.shape[-2:])).copy()
