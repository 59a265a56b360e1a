"""Differentiable per-pose metrics of a design, batch last (``q`` is ``(d, B)``), and the
compiled region, pose and cable-length kernels the objective and the optimiser call."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import _soa as s
from .. import sets
from .._acceleration_set import accel_map, accel_set, kept_rows
from .._errors import InputError
from .._jax import float64
from .._soa import Mat
from ..interference import traced_clearances
from ..metrics import kappa_kernel
from ..model import Robot
from ..multibody import cable_jacobian, force_bounds, joint_actuation, mass_and_gravity
from ._params import Design

Array = jax.Array


#: The differentiable per-pose metrics of :func:`metric`.
METRICS = ("seacm", "capacity_margin", "wcw_margin", "kappa")

#: Poses per step of the objective's loop over a region: bounds the memory of the
#: reverse pass (its residuals are kept per step), whatever the region's size.
REGION_CHUNK = 2048


def batch_first(x: Array) -> Array:
    return jnp.moveaxis(x, -1, 0)


def _facet_slacks(
    normals: Array,
    valid: Array,
    gens: Array,
    lo: Array,
    hi: Array,
    centre: Array,
    points: Array | None,
) -> tuple[Array, Array]:
    """``h(+-n) - (+-n).p`` for every facet ``+-n`` of {c + G f : lo <= f <= hi} and point
    ``p`` (``(B, P, d)``, the origin when None): shape ``(B, P * 2C)``, with validity."""
    both = jnp.concatenate([normals, -normals], axis=-2)  # (B, 2C, d)
    ok = jnp.concatenate([valid, valid], axis=-1)
    offsets = sets.support_kernel(gens, lo, hi, centre, both)  # (B, 2C)
    if points is None:
        return offsets, ok
    slack = offsets[:, None, :] - jnp.einsum("bpd,bfd->bpf", points, both)
    nb = slack.shape[0]
    return slack.reshape(nb, -1), jnp.broadcast_to(ok[:, None, :], slack.shape).reshape(nb, -1)


def _seacm_facets(robot: Robot, q: Array) -> tuple[Array, Array]:
    """Per pose of ``q (d, B)``, the slack of the origin to every facet of A_a(q, 0)
    (eq. 9): ``(B, 2C)`` and which facets are valid. The facets are the cross-product normals
    of every (d-1)-subset (the construction of :func:`cablecap.sets.facets_kernel`, without
    its SVD: a flat set, which has none of these, is outside what a design can optimise)."""
    accel = accel_set(robot, q)
    gens, lo, hi, centre = accel.generators, accel.lower, accel.upper, accel.centre
    like = q[0]
    g = batch_first(s.stack_mat(gens, like))  # (B, d, m)
    low, high = batch_first(s.stack(lo, like)), batch_first(s.stack(hi, like))
    c = batch_first(s.stack(centre, like))
    normals, valid = sets.cross_normals(g * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    return _facet_slacks(normals, valid, g, low, high, c, None)


def _capacity_facets(robot: Robot, q: Array, wrenches: Array) -> tuple[Array, Array]:
    """Slack of every desired wrench vertex ``wrenches (P, d)`` to every facet of
    W_a(q) = {-L^T f + S tau} (eq. 3, a hybrid robot's joint actuators beside the cables),
    as :func:`cablecap.metrics.capacity_margin` (eq. 5): ``(B, 2C P)``; with unbounded
    joint actuators, in the rows R they leave (as there)."""
    qs = list(q)
    like = qs[0]
    _, jac = cable_jacobian(robot, qs)
    lo, hi = force_bounds(robot, qs)
    gens = -jnp.swapaxes(batch_first(s.stack_mat(jac, like)), -1, -2)  # (B, d, m)
    actuators = joint_actuation(robot)
    if actuators:
        units = np.zeros((robot.dof, len(actuators)))
        for c, gen in enumerate(actuators):
            units[gen.coordinate, c] = gen.sign
            lo, hi = [*lo, s.as_array(gen.lower, like)], [*hi, s.as_array(gen.upper, like)]
        gens = jnp.concatenate([gens, jnp.broadcast_to(units, (gens.shape[0], *units.shape))], -1)
    keep = np.array(kept_rows(robot), dtype=int)
    gens, wrenches = gens[:, keep], wrenches[:, keep]
    low, high = batch_first(s.stack(lo, like)), batch_first(s.stack(hi, like))
    normals, valid = sets.cross_normals(gens * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    points = jnp.broadcast_to(wrenches, (gens.shape[0], *wrenches.shape))
    centre = jnp.zeros(gens.shape[:-1], gens.dtype)
    return _facet_slacks(normals, valid, gens, low, high, centre, points)


def _wcw_facets(robot: Robot, q: Array) -> tuple[Array, Array]:
    """The wrench-closure margins sum_i max(0, +-n.g_i) of {G f : 0 <= f <= 1} over the
    facets ``+-n`` of A_a(q, 0) (as :func:`cablecap.metrics.wrench_closure` decides):
    ``(B, 2C)``; > 0 at every facet iff the cables positively span R^d."""
    gens = accel_set(robot, q).generators
    like = q[0]
    g = batch_first(s.stack_mat(gens, like))
    normals, valid = sets.cross_normals(g, sets.DEFAULT_RTOL)
    zeros = jnp.zeros(g.shape[:-2] + g.shape[-1:], g.dtype)
    return _facet_slacks(normals, valid, g, zeros, zeros + 1.0, zeros[..., : g.shape[-2]], None)


def _eig_radius(a: Mat) -> Array:
    """``max |eigenvalue|`` of symmetric nested-list matrices whose entries are ``(d, B)``
    (or constants), by ``eigvalsh``: differentiable where the extreme eigenvalue is simple,
    unlike the bisection of :func:`cablecap._soa.spectral_radius`."""
    like = next(e for row in a for e in row if not isinstance(e, float))
    mats = jnp.stack([jnp.stack([s.as_array(e, like) for e in row], -1) for row in a], -2)
    eig = jnp.linalg.eigvalsh(mats)  # (d, B, n)
    return jnp.max(jnp.abs(eig), axis=-1)


def softmin(
    values: Array, valid: Array, temperature: Array | float | None, axis: int | None = -1
) -> Array:
    """min over ``axis`` of the valid values, or their soft-min at ``temperature``."""
    masked = jnp.where(valid, values, jnp.inf)
    if temperature is None:
        return jnp.min(masked, axis=axis)
    return -temperature * jax.nn.logsumexp(-masked / temperature, axis=axis)


def per_pose(
    robot: Robot, q: Array, name: str, temperature: float | None, wrenches: Array | None
) -> Array:
    """The metric ``name`` at poses ``q (d, B)``: ``(B,)``."""
    if name != "kappa":
        return softmin(*facets_of(robot, q, name, wrenches), temperature)
    if robot.unbounded_coordinates:  # kappa in the quotient (cablecap._acceleration_set)
        to_accel = accel_map(robot, accel_set(robot, q))
    else:
        to_accel = s.cho_inverse(s.cholesky(mass_and_gravity(robot, list(q))[0]))
    return kappa_kernel(robot, q, to_accel, radius=_eig_radius)


def per_design[T](
    d: Design, x: Any, q: Any, fn: Callable[[Robot, Array], T]
) -> tuple[T, tuple[int, ...]]:
    """``fn(robot, poses (d, B))`` (outputs batch first, ``(B, ...)``) for the robot of
    ``x`` ((n,), or (..., n): a design per pose) at the poses ``q (..., d)``; also the batch
    shape."""
    qa = jnp.asarray(q, dtype=jnp.float64)
    if qa.ndim == 0 or qa.shape[-1] != d.robot.dof:
        raise InputError(f"q: trailing size must be d = {d.robot.dof}, got shape {qa.shape}")
    batch = qa.shape[:-1]
    xa = jnp.asarray(x, dtype=jnp.float64)
    if xa.shape != (d.size,) and xa.shape != (*batch, d.size):
        raise InputError(
            f"x: expected shape ({d.size},) or {(*batch, d.size)} (one design per pose), "
            f"got {xa.shape}"
        )
    flat = qa.reshape(-1, qa.shape[-1])
    if xa.ndim > 1 and d.pose_dependent_bounds:
        # A pose-dependent bound is evaluated per pose under the engine's own vmap, which
        # cannot pair a pose with its design's scale factors: map the designs instead.
        def one(xi: Array, qi: Array) -> T:
            out = fn(d.traced(xi), qi[:, None])
            return jax.tree.map(lambda v: v[0], out)

        return jax.vmap(one)(xa.reshape(-1, d.size), flat), batch
    if xa.ndim > 1:
        # One design per pose: the robot's numbers become arrays over the batch, and every
        # kernel, elementwise over the batch (cablecap._soa), gives each pose its own robot.
        xa = xa.reshape(-1, d.size).T
    return fn(d.traced(xa), flat.T), batch


@float64
def metric(
    d: Design,
    x: Any,
    q: Any,
    *,
    name: str = "seacm",
    temperature: Any = None,
    desired_wrenches: Any = None,
) -> Array:
    """A metric of the robot ``d.traced(x)`` at poses ``q``, differentiable in ``x``.

    Parameters
    ----------
    d : the design.
    x : array, shape (n,) or (..., n) — the design vector, one for every pose or one per
        pose (traced under ``jax.grad``, or concrete). With one per pose, the gradient of
        ``metric(...).sum()`` is every pose's own gradient, shape (..., n), in one pass.
    q : array, shape (..., d) — poses.
    name : ``"seacm"`` (eq. 9), ``"capacity_margin"`` (eq. 5, of ``desired_wrenches``
        (P, d), the origin when None),
        ``"wcw_margin"`` (min over facets of sum_i max(0, n.g_i), > 0 iff WCW) or
        ``"kappa"`` (eq. 22).
    temperature : None for the exact minimum over facets (gradient: the active facet's);
        T > 0 (a number or a traced scalar) for the soft-min surrogate (see the module
        docstring; kappa has none).

    Returns
    -------
    array, shape (...,). Differentiable with ``jax.grad``/``jax.jacfwd`` in ``x`` (and q).
    """
    if name not in METRICS:
        raise InputError(f"unknown metric {name!r} (known: {', '.join(METRICS)})")
    wrenches = desired_wrench_array(d, name, desired_wrenches)
    values, batch = per_design(
        d, x, q, lambda robot, flat: per_pose(robot, flat, name, temperature, wrenches)
    )
    return values.reshape(batch)


def facets_of(robot: Robot, q: Array, name: str, wrenches: Array | None) -> tuple[Array, Array]:
    if name == "seacm":
        return _seacm_facets(robot, q)
    if name == "wcw_margin":
        return _wcw_facets(robot, q)
    assert wrenches is not None
    return _capacity_facets(robot, q, wrenches)


def desired_wrench_array(d: Design, name: str, desired_wrenches: Any) -> Array | None:
    """The desired wrench vertices ``(P, d)`` of the capacity margin (the origin if None)."""
    if name != "capacity_margin":
        return None
    w = np.zeros((1, d.robot.dof)) if desired_wrenches is None else desired_wrenches
    out = jnp.atleast_2d(jnp.asarray(w, dtype=jnp.float64))
    if out.ndim != 2 or out.shape[-1] != d.robot.dof:
        raise InputError(f"desired_wrenches: expected shape (P, {d.robot.dof}), got {out.shape}")
    return out


@float64
def facets(
    d: Design, x: Any, q: Any, *, name: str = "seacm", desired_wrenches: Any = None
) -> tuple[Array, Array]:
    """Every facet's value of a minimum-over-facets metric (``"seacm"``: the slack of the
    origin to every facet ``+-n`` of A_a(q, 0); ``"capacity_margin"``: of every desired
    wrench vertex to every facet of W_a; ``"wcw_margin"``), for the robot of ``x`` ((n,)
    or (..., n), as in :func:`metric`) at poses ``q (..., d)``: ``(values (..., K),
    valid (..., K))`` (invalid rows: degenerate subsets); the metric is the minimum of the
    valid values."""
    if name not in METRICS or name == "kappa":
        raise InputError(f"facets: {name!r} is not one of seacm, capacity_margin, wcw_margin")
    wrenches = desired_wrench_array(d, name, desired_wrenches)
    (values, valid), batch = per_design(
        d, x, q, lambda robot, flat: facets_of(robot, flat, name, wrenches)
    )
    return values.reshape(*batch, -1), valid.reshape(*batch, -1)


# ---------------------------------------------------------------------------------------------
# Objectives over a region of poses and their optimisation
# ---------------------------------------------------------------------------------------------


def _region_kernel(
    d: Design, kind: str, threshold: float, x: Array, qs: Array, weight: Array, temperature: Array
) -> tuple[Array, Array]:
    """``(surrogate, hard)`` objective of the robot of ``x`` over the poses ``qs (K, d, C)``
    (``weight (K, C)``: 1 for a pose of the region, 0 for padding), both to maximise."""
    robot = d.traced(x)

    def chunk(q: Array) -> tuple[Array, Array]:
        values, valid = _seacm_facets(robot, q)
        return softmin(values, valid, None), softmin(values, valid, temperature)

    hard, soft = jax.lax.map(chunk, qs)  # (K, C) each
    real = weight > 0
    count = jnp.sum(weight)
    if kind == "worst-seacm":
        # softmin over poses of the per-pose softmins = one softmin over every (pose, facet).
        return softmin(soft, real, temperature, axis=None), jnp.min(jnp.where(real, hard, jnp.inf))
    if kind == "mean-seacm":
        return jnp.sum(weight * soft) / count, jnp.sum(weight * hard) / count
    inside = jax.nn.sigmoid((soft - threshold) / temperature)
    return jnp.sum(weight * inside) / count, jnp.sum(weight * (hard >= threshold)) / count


def _per_pose_kernel(d: Design, x: Array, qs: Array) -> Array:
    robot = d.traced(x)
    return jax.lax.map(lambda q: softmin(*_seacm_facets(robot, q), None), qs)


@functools.cache
def compiled_region(d: Design, kind: str, threshold: float) -> Callable[..., Any]:
    """The jitted surrogate, exact objective and gradient: one per (design, objective), its
    shapes (the region's chunks) and the temperature traced, so regions of one size and
    every temperature stage share a compilation."""
    kernel = functools.partial(_region_kernel, d, kind, threshold)
    return jax.jit(jax.value_and_grad(kernel, has_aux=True))


@functools.cache
def compiled_poses(d: Design) -> Callable[..., Any]:
    """The jitted exact SEACM over a region's chunks, one per design."""
    return jax.jit(functools.partial(_per_pose_kernel, d))


def _lengths_kernel(d: Design, x: Array, qs: Array, weight: Array) -> Array:
    """Per cable, its shortest length (m) over the poses ``qs (K, d, C)`` of the robot of
    ``x``: ``(m,)`` (lengths by :func:`cablecap.multibody.cable_jacobian`, the Jacobian
    itself unused and dropped by XLA)."""
    robot = d.traced(x)

    def chunk(q: Array) -> Array:
        lengths, _ = cable_jacobian(robot, list(q))
        return jnp.stack([s.as_array(v, q[0]) for v in lengths])  # (m, C)

    per = jax.lax.map(chunk, qs)  # (K, m, C)
    return jnp.min(jnp.where(weight[:, None, :] > 0, per, jnp.inf), axis=(0, 2))


def _clearances_kernel(d: Design, x: Array, qs: Array, weight: Array) -> Array:
    """Per pair that can interfere (:func:`cablecap.interference.pairs` of the design's
    robot), its least signed clearance (m) over the poses ``qs (K, d, C)`` of the robot of
    ``x``: ``(P,)``."""
    robot = d.traced(x)

    def chunk(q: Array) -> Array:
        return traced_clearances(robot, q.T, like=d.robot).T  # (P, C)

    per = jax.lax.map(chunk, qs)  # (K, P, C)
    return jnp.min(jnp.where(weight[:, None, :] > 0, per, jnp.inf), axis=(0, 2))


@functools.cache
def compiled_clearances(d: Design) -> Callable[..., Any]:
    """The jitted least clearance per pair over a region and its Jacobian ``(P, n)`` in the
    design (the closest pose's gradient: a minimum over poses), one per design."""
    kernel = functools.partial(_clearances_kernel, d)
    return jax.jit(lambda x, qs, w: (kernel(x, qs, w), jax.jacrev(kernel)(x, qs, w)))


@functools.cache
def compiled_lengths(d: Design) -> Callable[..., Any]:
    """The jitted shortest length per cable over a region and its Jacobian ``(m, n)`` in
    the design (the active pose's gradient: a minimum over poses), one per design."""
    kernel = functools.partial(_lengths_kernel, d)
    return jax.jit(lambda x, qs, w: (kernel(x, qs, w), jax.jacrev(kernel)(x, qs, w)))
