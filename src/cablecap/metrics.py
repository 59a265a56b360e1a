"""The paper's metrics, as small functions of the dynamics and the zonotope geometry.

- capacity margin s(q) (eq. 5) of the available wrench set W_a (eq. 3);
- available acceleration set A_a(q, qdot) (eq. 7) and the ACM rho(q, qdot) (eq. 8), with
  the contraction for a bounded external wrench (footnote b);
- SEACM varrho(q) = rho(q, 0) with A_d = {0} (eq. 9), capability radius (eq. 15);
- Coriolis bound kappa(q) (eq. 22) and the speed bound sqrt(SEACM / kappa) (eq. 14);
- wrench closure and static equilibrium.

Every public function takes q of shape (..., d) and returns arrays of shape (...,).

On a robot with unbounded joint actuators (:attr:`cablecap.Robot.unbounded_coordinates`, k
of them) the wrench set is W = Z + span(E_U) and A_a a cylinder along V = span(M^-1 E_U):
the acceleration metrics (SEACM, ACM, WCW, kappa) are those of its projection onto V^perp,
a (d - k)-dimensional zonotope (:mod:`cablecap._acceleration_set`: a ball lies in the
cylinder iff its projection lies in the projection), and the wrench metrics (capacity
margin, wrench feasibility) those of the rows the free actuators leave. The user guide
says what each then means.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from . import _soa as s
from . import bounds, interference, registry, sets
from . import multibody as mb
from ._acceleration_set import AccelSet, accel_map, accel_set, kept_rows, project
from ._batch import batched, check_q
from ._errors import InputError
from ._jax import float64
from ._soa import Mat, Scalar, Vec
from .model import Robot

Array = jax.Array

#: |SEACM| below this fraction of the set's size (sum of generator extents) is a point on a
#: facet: rounding, not capability.
ON_FACET_RTOL = 1e-12

#: Relative tolerance of the wrench-closure test (the origin strictly inside).
WCW_RTOL = 1e-9

#: The metrics :func:`evaluate` computes pose by pose (see :mod:`cablecap.registry`).
METRICS = registry.names("pose")


# ---------------------------------------------------------------------------------------------
# Batch-last kernels: q (d, B); see cablecap._soa
# ---------------------------------------------------------------------------------------------


def _min_valid(values: list[Scalar], valid: list[Array]) -> Array:
    """min of ``values`` where ``valid`` (inf where none is)."""
    return functools.reduce(
        jnp.minimum, [jnp.where(ok, v, jnp.inf) for v, ok in zip(values, valid, strict=True)]
    )


def _closed_form_margins(rows: sets.FacetRows, c0: Vec, sizes: list[Array]) -> tuple[Array, Array]:
    """For ``m <= d + 1``: the signed distance of the origin to c0 + sum_i [0, x_i] (eq. 9
    for A_a(q, 0)) and the wrench-closure margin min_{+-n} sum_i max(0, +-n.g_i), from the
    normals and closed-form reaches of :func:`cablecap.sets.householder_facets`."""
    assert rows.reach is not None
    along: list[Scalar] = []
    against: list[Scalar] = []
    spread: list[Scalar] = []
    for normal, hits in zip(rows.normals, rows.reach, strict=True):
        on_x = [h * rows.lengths[i] for i, h in hits.items()]  # n.x_i, nonzero off the subset
        on_g = [h * sizes[i] for i, h in hits.items()]
        level = s.dot(normal, c0)
        along.append(s.add(level, s.total([jnp.maximum(t, 0.0) for t in on_x])))  # h(n)
        against.append(s.sub(s.total([jnp.maximum(-t, 0.0) for t in on_x]), level))  # h(-n)
        gain = s.total([jnp.maximum(t, 0.0) for t in on_g])
        loss = s.total([jnp.maximum(-t, 0.0) for t in on_g])
        spread.append(jnp.minimum(gain, loss))
    distance = jnp.minimum(_min_valid(along, rows.valid), _min_valid(against, rows.valid))
    return distance, _min_valid(spread, rows.valid)


def _set_arrays(q: Array, accel: AccelSet) -> dict[str, Array]:
    """A_a(q, 0) as arrays, batch last: gens (d, m, B), lo and hi (m, B), centre (d, B)."""
    like = q[0]
    return {
        "gens": s.stack_mat(accel.generators, like),
        "lo": s.stack(accel.lower, like),
        "hi": s.stack(accel.upper, like),
        "centre": jnp.stack([s.as_array(c, like) for c in accel.centre]),
    }


def _set_metrics(robot: Robot, q: Array, accel: AccelSet) -> dict[str, Array]:
    """SEACM (eq. 9) and wrench closure of A_a(q, 0) at poses ``q (d, B)``, from the facet
    normals of the Householder kernel (``trusted`` says where they hold; the caller
    recomputes the rest with the general kernel from the set it also returns)."""
    gens, lo, hi = accel.generators, accel.lower, accel.upper
    like = q[0]
    d, m = len(gens), len(gens[0]) if gens else 0
    if d == 0:  # every coordinate has an unbounded actuator: A_a is all of R^d
        inf = jnp.full(like.shape, jnp.inf, like.dtype)
        return {
            "gens": jnp.zeros((0, len(lo), *like.shape), like.dtype),
            "lo": s.stack(lo, like),
            "hi": s.stack(hi, like),
            "centre": jnp.zeros((0, *like.shape), like.dtype),
            "trusted": jnp.ones(like.shape, bool),
            "seacm": inf,
            "wcw": jnp.ones_like(inf),
        }
    centre = [s.as_array(c, like) for c in accel.centre]
    out = _set_arrays(q, accel)
    undefined = functools.reduce(
        jnp.logical_or, [jnp.isnan(s.as_array(g, like)) for row in gens for g in row]
    )
    if d < 2 or m < d:  # no fast kernel: the general one decides every set
        out["trusted"] = jnp.zeros(like.shape, bool)
        out["seacm"] = out["wcw"] = jnp.full(like.shape, jnp.nan, like.dtype)
        return out
    ranges = [b - a for a, b in zip(lo, hi, strict=True)]
    extents = [[s.mul(g, r) for g, r in zip(row, ranges, strict=True)] for row in gens]
    # Not normalized: sets of extreme scale come back untrusted, for _patch_untrusted.
    rows = s.barrier(
        sets.householder_facets(extents, sets.DEFAULT_RTOL, normalize=False, lapack=mb.is_dense(d))
    )
    # The set is c0 + sum_i [0, x_i] with c0 = c + G f_min: its support along n is
    # h(n) = n.c0 + sum_i max(0, n.x_i).
    c0 = [s.add(c, s.dot(row, lo)) for c, row in zip(centre, gens, strict=True)]
    sizes = [jnp.sqrt(s.dot(col, col)) for col in zip(*gens, strict=True)]  # |g_i|
    trusted = rows.trusted
    if rows.reach is None:  # m > d + 1: every (d-1)-subset, in a loop
        seacm, margin = sets.scan_margins(extents, c0, gens, sets.DEFAULT_RTOL)
        trusted = trusted & jnp.isfinite(seacm)
    else:
        seacm, margin = _closed_form_margins(rows, c0, sizes)
    # The origin exactly on a facet (e.g. a = 0 at a corner, f = f_min and no gravity) comes
    # out as +-1e-16 from rounding; snap it to 0 so the pose is in the SW but not the PCW.
    scale = s.total(rows.lengths)
    seacm = jnp.where(jnp.abs(seacm) <= ON_FACET_RTOL * scale, 0.0, seacm)
    # Wrench closure (see _wrench_closure): the origin interior to {G f : 0 <= f <= 1},
    # whose support along +-n is sum_i max(+-n.g_i, 0).
    wcw = (margin > WCW_RTOL * functools.reduce(jnp.maximum, sizes)).astype(like.dtype)
    out["trusted"] = trusted & ~undefined
    out["seacm"] = jnp.where(undefined, jnp.nan, seacm)
    out["wcw"] = jnp.where(undefined, jnp.nan, wcw)
    return out


def kappa_kernel(
    robot: Robot,
    q: Array,
    to_accel: Mat,
    *,
    radius: Callable[[Mat], Array] = s.spectral_radius,
) -> Array:
    """kappa (eq. 22) = sqrt(sum_i sigma_max(P_i)^2), P_i = sum_j (M^-1)_ij N_j, at poses
    ``q (d, B)``, with ``to_accel`` M^-1 (d x d entries) or, for a robot with unbounded
    joint actuators, Q^T M^-1 (n x d, :func:`cablecap._acceleration_set.accel_map`): then
    ||Q^T M^-1 C|| <= kappa ||qdot||^2 bounds the Coriolis term in the directions the
    quotient set measures (along V an actuator absorbs any of it). Each P_i is symmetric
    (so is each N_j), hence sigma_max is its largest |eigenvalue|, by ``radius`` (default
    :func:`cablecap._soa.spectral_radius`, whose bisection has no useful derivative:
    :mod:`cablecap.design` passes an eigendecomposition instead)."""
    qs = list(q)
    like = qs[0]
    d, rows = robot.dof, len(to_accel)
    if rows == 0:  # every coordinate free: nothing for the Coriolis term to spoil
        return jnp.zeros_like(like)
    if mb.is_dense(d):
        return _kappa_dense(robot, qs, to_accel)
    n = mb.christoffel(robot, qs)
    p = [
        [
            [s.total([s.mul(to_accel[i][j], n[j][a][b]) for j in range(d)]) for b in range(d)]
            for a in range(d)
        ]
        for i in range(rows)
    ]
    # The matrices P_i share one loop: each entry an array (rows, B) over i and poses.
    stacked: Mat = [
        [
            0.0
            if all(s.is_zero(p[i][a][b]) for i in range(rows))
            else jnp.stack([s.as_array(p[i][a][b], like) for i in range(rows)])
            for b in range(d)
        ]
        for a in range(d)
    ]
    if all(s.is_zero(e) for row in stacked for e in row):
        return jnp.zeros_like(like)
    sig = radius(stacked)  # (d, B): sigma_max(P_i), P_i symmetric
    return jnp.sqrt(functools.reduce(jnp.add, list(sig * sig)))


def _kappa_dense(robot: Robot, qs: list[Array], to_accel: Mat) -> Array:
    """:func:`kappa_kernel` in the dense form (:data:`cablecap.multibody.DENSE_DOF`): N and
    P_i = sum_j (M^-1)_ij N_j as arrays, and sigma_max(P_i) = max |eigenvalue| by
    ``eigvalsh`` (LAPACK; jaxlib >= 0.11.1 runs it safely from many threads): the unrolled
    Householder bisection grows as d^3 per matrix."""
    m_inv = s.stack_mat(to_accel, qs[0])  # (rows, d, B), row i of M^-1 (or Q^T M^-1)
    p = jnp.einsum("ij...,jab...->...iab", m_inv, mb.christoffel_array(robot, qs))
    sig = jnp.max(jnp.abs(jnp.linalg.eigvalsh(p)), axis=-1)  # (B, d)
    return jnp.sqrt(jnp.sum(sig * sig, axis=-1))


def _metrics_kernel(
    robot: Robot, q: Array, sets_wanted: bool, kappa_wanted: bool, enumerate_facets: bool = True
) -> dict[str, Array]:
    """The batch-last program behind :func:`evaluate`: one XLA program, dynamics shared.
    Without ``enumerate_facets`` the sets come back as arrays, for :mod:`cablecap.bounds`."""
    accel = accel_set(robot, q)  # M and its factor shared by both
    out: dict[str, Array] = {}
    if sets_wanted:
        out = _set_metrics(robot, q, accel) if enumerate_facets else _set_arrays(q, accel)
    if kappa_wanted:
        out["kappa"] = kappa_kernel(robot, q, accel_map(robot, accel))
    return out


# ---------------------------------------------------------------------------------------------
# The general kernel, for the sets the Householder kernel does not trust (flat, nearly flat)
# ---------------------------------------------------------------------------------------------


def _wrench_closure(gens: Array, normals: Array, valid: Array) -> Array:
    """Columns of ``gens (d, m)`` positively span R^d  <=>  the origin is interior to the
    zonotope {gens f : 0 <= f <= 1} (a small ball around 0 then lies in the cone they
    generate).

    Positive spanning is invariant under the invertible map M^-1, so the acceleration-set
    generators -M^-1 L^T serve as well as -L^T, and the facet normals of A_a (which depend
    only on the generators' directions) are reused: only the offsets change.
    """
    zeros = jnp.zeros(gens.shape[-1], dtype=gens.dtype)
    # The centre has d entries, the bounds m: with fewer cables than coordinates (m < d)
    # a slice of the m zeros would be too short.
    centre = jnp.zeros(gens.shape[-2], dtype=gens.dtype)
    offsets = sets.support_kernel(gens, zeros, zeros + 1.0, centre, normals)
    margin = jnp.min(jnp.where(valid, offsets, jnp.inf))
    scale = jnp.max(jnp.linalg.norm(gens, axis=0))
    return (margin > WCW_RTOL * scale).astype(gens.dtype)


@jax.jit
def _general_set_metrics(a: dict[str, Array]) -> dict[str, Array]:
    """SEACM and wrench closure of sets ``gens (P, d, m)`` ... by the general facet kernel
    (all minors, an SVD for flatness): exact for every set, slower."""
    gens, lo, hi, centre = a["gens"], a["lo"], a["hi"], a["centre"]
    normals, offsets, valid = sets.facets_kernel(gens, lo, hi, centre)
    zero = jnp.zeros((*gens.shape[:-2], 1, gens.shape[-2]), dtype=gens.dtype)
    seacm = sets.signed_distance_kernel(normals, offsets, valid, zero)[..., 0]
    scale = jnp.sum(jnp.linalg.norm(gens, axis=-2) * (hi - lo), axis=-1)
    seacm = jnp.where(jnp.abs(seacm) <= ON_FACET_RTOL * scale, 0.0, seacm)
    return {"seacm": seacm, "wcw": jax.vmap(_wrench_closure)(gens, normals, valid)}


def _first(x: Array) -> Array:
    """Batch axis from last to first, for the batch-first general facet kernel."""
    return jnp.moveaxis(x, -1, 0)


def _general_distance(
    gens: Array, lo: Array, hi: Array, centre: Array, points: Array, shrink: Array | None
) -> Array:
    """min over the points ``(B, P, d)`` and the facets of {c + G f} (``gens (B, d, m)``) of
    the signed distance, each facet pulled in by ``|n^T shrink|`` when given (footnote b:
    the support of M^-1 B(w) along n is w ||M^-T n||); NaN where a generator is NaN (a
    zero-length cable has no direction)."""
    normals, offsets, valid = sets.facets_kernel(gens, lo, hi, centre)
    if shrink is not None:
        offsets = offsets - jnp.linalg.norm(
            jnp.einsum("...fd,...de->...fe", normals, shrink), axis=-1
        )
    dist = jnp.min(sets.signed_distance_kernel(normals, offsets, valid, points), axis=-1)
    return jnp.where(jnp.any(jnp.isnan(gens), axis=(-2, -1)), jnp.nan, dist)


def _require_enumerable(robot: Robot, what: str) -> None:
    """The general facet kernel holds all C(m, d-1) normals of a pose at once: refuse,
    before allocating, the robots whose work estimate is above the enumeration limit."""
    work = work_estimate(robot)
    if work.method != bounds.EXACT:
        raise InputError(
            f"{what}: robot {robot.name!r} (d = {robot.dof}, m = {robot.n_cables}) has "
            f"C({robot.n_cables}, {robot.dof - 1}) = {work.subsets_per_pose:.3g} facet "
            f"subsets per pose, above cablecap.bounds.ENUMERATION_LIMIT = "
            f"{bounds.ENUMERATION_LIMIT:.3g}; only the SEACM (seacm_bounds, evaluate) "
            "serves it"
        )


def _acm_kernel(robot: Robot, q: Array, *rest: Any) -> Array:
    """ACM (eq. 8) at poses ``q (d, B)``: ``rest`` is ``(qdot (d, B), desired (P, d, B),
    w_ext)`` or, for the SEACM with an external wrench bound, ``(None, w_ext)``."""
    if rest[0] is None:
        qdot, desired, w_ext = None, jnp.zeros((1, robot.dof, q.shape[-1]), q.dtype), rest[1]
    else:
        qdot, desired, w_ext = rest
    accel = accel_set(robot, q, qdot)
    gens, lo, hi, centre = accel.generators, accel.lower, accel.upper, accel.centre
    like = q[0]
    shrink = None
    if w_ext:  # the support of M^-1 B(w) (or Q^T M^-1 B(w)) along n: w ||n^T to_accel||
        shrink = w_ext * _first(s.stack_mat(accel_map(robot, accel), like))
    if not gens:  # every coordinate free: every acceleration is available
        return jnp.full(like.shape, jnp.inf, like.dtype)
    return _general_distance(
        _first(s.stack_mat(gens, like)),
        _first(s.stack(lo, like)),
        _first(s.stack(hi, like)),
        _first(s.stack(centre, like)),
        _first(project(robot, accel, desired)),  # a cylinder's distances live in V^perp
        shrink,
    )


def _capacity_kernel(robot: Robot, q: Array, wrenches: Array, with_gravity: bool) -> Array:
    """Capacity margin (eq. 5) of W_a = {-L^T f} (eq. 3) against desired wrench vertices
    ``(P, d, B)``; with gravity, of G(q) + W_d (eq. 4 at rest)."""
    qs = list(q)
    like = qs[0]
    _, jac = mb.cable_jacobian(robot, qs)
    lo, hi = mb.force_bounds(robot, qs)
    gens = -jnp.swapaxes(s.stack_mat(jac, like), 0, 1)  # (d, m, B)
    actuators = mb.joint_actuation(robot)
    if actuators:  # a hybrid robot: W = {-L^T f + S tau}
        units = np.zeros((robot.dof, len(actuators)))
        for k, gen in enumerate(actuators):
            units[gen.coordinate, k] = gen.sign
            lo, hi = [*lo, s.as_array(gen.lower, like)], [*hi, s.as_array(gen.upper, like)]
        gens = jnp.concatenate(
            [gens, jnp.broadcast_to(units[..., None], (*units.shape, like.shape[-1]))], axis=1
        )
    if with_gravity:
        wrenches = wrenches + s.stack(mb.mass_and_gravity(robot, qs)[1], like)[None]
    # W = Z + span(E_U): the free tau_U meet rows U whatever they are, so the margin is the
    # zonotope's in the other rows (deleting rows is the orthogonal projection here).
    keep = kept_rows(robot)
    if not keep:
        return jnp.full(like.shape, jnp.inf, like.dtype)
    return _general_distance(
        _first(gens[np.array(keep)]),
        _first(s.stack(lo, like)),
        _first(s.stack(hi, like)),
        jnp.zeros((like.shape[-1], len(keep)), like.dtype),
        _first(wrenches[:, np.array(keep)]),
        None,
    )


def _patch_untrusted(out: dict[str, Any]) -> dict[str, Any]:
    """Per chunk: recompute the sets the fast kernel did not trust with the general one,
    in fixed-size calls (so a set's result never depends on which others share its call),
    and drop the sets themselves."""
    out = dict(out)
    if "seacm" not in out:
        return out
    batch = {k: out.pop(k) for k in ("gens", "lo", "hi", "centre")}
    trusted = np.asarray(out.pop("trusted"))
    seacm, wcw = np.array(out["seacm"]), np.array(out["wcw"])
    undefined = np.isnan(np.asarray(batch["gens"])).any(axis=(-2, -1))
    rest = np.flatnonzero(~trusted & ~undefined)
    size = sets.fallback_batch(*batch["gens"].shape[-2:])  # leaves (B, d, m)
    for start in range(0, rest.size, size):
        index = rest[start : start + size]
        padded = np.resize(index, size)  # repeats: same results, written twice
        # batch-first (P, d, m) etc. from the chunk's batch-first leaves
        general = _general_set_metrics(
            {k: jnp.asarray(np.asarray(v)[padded]) for k, v in batch.items()}
        )
        seacm[index] = np.asarray(general["seacm"])[: index.size]
        wcw[index] = np.asarray(general["wcw"])[: index.size]
    out["seacm"], out["wcw"] = seacm, wcw
    return out


def _bounded(out: dict[str, Any]) -> dict[str, Any]:
    """Per chunk, for sets too large to enumerate: the SEACM as the upper bound of
    :func:`cablecap.bounds.zonotope_bounds` (a real facet's value, found by local search;
    ``lower`` beside it), wrench closure by an LP; the sets themselves dropped."""
    out = dict(out)
    if "gens" not in out:
        return out
    batch = {k: np.asarray(out.pop(k)) for k in ("gens", "lo", "hi", "centre")}
    out["seacm_lower"], out["seacm"] = bounds.zonotope_bounds(
        batch["gens"], batch["lo"], batch["hi"], batch["centre"]
    )
    undefined = np.isnan(batch["gens"]).any(axis=(-2, -1))
    closure = bounds.positively_spanning(np.nan_to_num(batch["gens"]))
    out["wcw"] = np.where(undefined, np.nan, closure.astype(float))
    return out


#: Poses per chunk when the SEACM is bounded pose by pose (seconds each for 24 DoF): the
#: progress callback then reports every few seconds.
BOUNDS_CHUNK = 8


def work_estimate(robot: Robot, poses: int = 1) -> bounds.WorkEstimate:
    """The exact SEACM's work at ``poses`` poses, and the method :func:`evaluate` takes."""
    # unbounded joint actuators leave d - k dimensions (cablecap._acceleration_set)
    return bounds.estimate(robot.dof - len(robot.unbounded_coordinates), robot.n_cables, poses)


def _evaluate_sets(
    robot: Robot,
    qa: np.ndarray,
    parts: frozenset[str],
    chunk: int | None,
    progress: Callable[[int], None] | None,
) -> dict[str, np.ndarray]:
    """The kernel's output at poses ``qa (..., d)``, by the method the work estimate picks."""
    exact = work_estimate(robot).method == bounds.EXACT or "sets" not in parts
    return batched(
        robot,
        _metrics_kernel,
        qa,
        static=("sets" in parts, "kappa" in parts, exact),
        chunk=chunk if exact else min(chunk or BOUNDS_CHUNK, BOUNDS_CHUNK),
        progress=progress,
        post=(_patch_untrusted,) if exact else (_bounded,),
    )


@float64
def evaluate(
    robot: Robot,
    q: ArrayLike,
    names: tuple[str, ...] = METRICS,
    *,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Several metrics at once at poses ``q (..., d)``: a dict of ``(...,)`` arrays.

    ``names`` from :data:`METRICS`, and the clearance metrics ``clearance`` (m) and ``ifw``
    (:func:`cablecap.clearance`, a kernel of its own). Conditions (sw, pcw, wcw, ifw) come
    back as float arrays with NaN where the pose could not be evaluated (e.g. a
    zero-length cable). ``progress`` is called with the number of poses done after every
    chunk of the fused kernel.

    Where an exact SEACM would visit more than :data:`cablecap.bounds.ENUMERATION_LIMIT`
    facet subsets per pose (:func:`work_estimate`), ``seacm`` is the upper bound of
    :func:`seacm_bounds` (the lowest facet its local search finds) and ``wcw`` comes from an
    LP; :func:`seacm_bounds` gives the certified lower bound too.
    """
    problem = registry.unknown(names, ("pose", "clearance"))
    if problem:
        raise InputError(problem)
    qa = check_q(robot, q)
    parts = registry.parts(names)
    out = _evaluate_sets(robot, qa, parts, chunk, progress) if parts else {}
    if any(registry.METRICS[n].scope == "clearance" for n in names):
        least = interference.clearance(robot, qa)
        out["clearance"] = least
        out["ifw"] = np.where(np.isnan(least), np.nan, (least >= 0.0).astype(float))
    for name in names:
        derive = registry.METRICS[name].derive
        if derive is not None:
            out[name] = derive(out)
    return {k: out[k] for k in names}


@float64
def seacm(robot: Robot, q: ArrayLike, w_ext: float = 0.0) -> np.ndarray:
    """SEACM varrho(q) (eq. 9), rad/s^2 (or m/s^2): the radius of the largest ball of
    accelerations about 0 inside A_a(q, 0). ``w_ext`` bounds an unknown external wrench
    (footnote b). q ``(..., d)`` -> ``(...,)``; NaN where a cable has zero length."""
    if not w_ext:
        return evaluate(robot, q, ("seacm",))["seacm"]
    qa = check_q(robot, q)
    _require_enumerable(robot, "seacm with w_ext")
    return batched(robot, _acm_kernel, qa, static=(None, float(w_ext)))


@float64
def seacm_bounds(
    robot: Robot,
    q: ArrayLike,
    *,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> bounds.SeacmBounds:
    """Bounds on the SEACM (eq. 9) at poses ``q (..., d)``, and the method that gave them.

    Exact (``lower == upper``, method :data:`cablecap.bounds.EXACT`) where the work
    estimate allows the facet enumeration; otherwise (:data:`cablecap.bounds.BOUNDS`) the
    lower bound certified by :func:`cablecap.bounds.zonotope_bounds` and, as the upper, the
    value of the lowest facet its local search finds (what :func:`seacm` returns).
    ``lower``, ``upper``: ``(...,)``, NaN where a cable has zero length.
    """
    qa = check_q(robot, q)
    method = work_estimate(robot).method
    out = _evaluate_sets(robot, qa, frozenset({"sets"}), chunk, progress)
    lower = out["seacm"] if method == bounds.EXACT else out["seacm_lower"]
    return bounds.SeacmBounds(np.asarray(lower), np.asarray(out["seacm"]), method)


@float64
def kappa(robot: Robot, q: ArrayLike) -> np.ndarray:
    """kappa(q) (eq. 22): ||M^-1 C(q, qdot)|| <= kappa ||qdot||^2. q ``(..., d)`` -> ``(...,)``."""
    return evaluate(robot, q, ("kappa",))["kappa"]


@float64
def acm(
    robot: Robot,
    q: ArrayLike,
    qdot: ArrayLike,
    desired: ArrayLike | None = None,
    *,
    w_ext: float = 0.0,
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
    _require_enumerable(robot, "acm")
    verts = _vertices(robot, desired, qa.shape[:-1], "desired")
    return batched(robot, _acm_kernel, qa, qd, verts, static=(float(w_ext),))


@float64
def capacity_margin(robot: Robot, q: ArrayLike, desired_wrenches: ArrayLike) -> np.ndarray:
    """Capacity margin s(q) (eq. 5) of W_a(q) for desired wrench vertices ``(P, d)`` or
    ``(..., P, d)`` (N or N m). q ``(..., d)`` -> ``(...,)``; >= 0 iff W_d is inside W_a."""
    qa = check_q(robot, q)
    _require_enumerable(robot, "capacity_margin")
    verts = _vertices(robot, desired_wrenches, qa.shape[:-1], "desired_wrenches")
    return batched(robot, _capacity_kernel, qa, verts, static=(False,))


@float64
def wrench_feasibility(robot: Robot, q: ArrayLike, desired_wrenches: ArrayLike) -> np.ndarray:
    """Wrench-feasible workspace margin (eq. 4 with W_d offset by gravity): the capacity
    margin of G(q) + W_d in W_a(q), for external wrench vertices ``(P, d)``. >= 0 iff the
    robot can hold pose q at rest against every wrench of W_d (its convex hull)."""
    qa = check_q(robot, q)
    _require_enumerable(robot, "wrench_feasibility")
    verts = _vertices(robot, desired_wrenches, qa.shape[:-1], "desired_wrenches")
    return batched(robot, _capacity_kernel, qa, verts, static=(True,))


@float64
def dynamic_margin(
    robot: Robot,
    q: ArrayLike,
    desired_accelerations: ArrayLike | None = None,
    *,
    speed: float = 0.0,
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
def wrench_closure(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Whether the columns of -L^T positively span R^d (WCW condition), ``(...,)`` bool.
    Poses that cannot be evaluated (zero-length cable) are False."""
    out = evaluate(robot, q, ("wcw",))["wcw"]
    return np.nan_to_num(out, nan=0.0).astype(bool)


@float64
def static_equilibrium(robot: Robot, q: ArrayLike) -> np.ndarray:
    """Whether the robot can hold pose q at rest within its force bounds: SEACM >= 0
    (eq. 18), equivalently G(q) in W_a(q). ``(...,)`` bool, False where not evaluable."""
    return np.nan_to_num(seacm(robot, q), nan=-1.0) >= 0.0


@float64
def speed_bound(robot: Robot, q: ArrayLike) -> np.ndarray:
    """sqrt(SEACM / kappa) (eq. 14): below this joint speed the ACM stays >= 0."""
    return evaluate(robot, q, ("speed_bound",))["speed_bound"]


def capability_radius(seacm_value: np.ndarray) -> np.ndarray:
    """Radius of the capability hypersphere (eq. 15): the SEACM where positive, else 0."""
    return np.maximum(np.asarray(seacm_value, dtype=float), 0.0)


def box(half_widths: ArrayLike, center: ArrayLike | None = None) -> np.ndarray:
    """Vertices ``(2^d, d)`` of the box ``center +- half_widths``: a desired wrench or
    acceleration set given as a box (for :func:`wrench_feasibility`, :func:`acm`,
    :func:`dynamic_margin` and ``evaluate_grid``'s desired sets)."""
    h = np.atleast_1d(np.asarray(half_widths, dtype=float))
    c = np.zeros_like(h) if center is None else np.asarray(center, dtype=float)
    if h.ndim != 1 or c.shape != h.shape or not np.all(np.isfinite(h)) or np.any(h < 0):
        raise InputError(f"box: half-widths must be finite, >= 0 and match the centre, got {h}")
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * h.size, indexing="ij")).reshape(h.size, -1).T
    return c + signs * h


def _vertices(robot: Robot, v: ArrayLike | None, batch: tuple[int, ...], name: str) -> np.ndarray:
    d = robot.dof
    arr = np.zeros((1, d)) if v is None else np.asarray(v, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim < 2 or arr.shape[-1] != d:
        raise InputError(f"{name}: vertices must have shape (P, {d}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: vertices are not finite")
    return np.broadcast_to(arr, (*batch, *arr.shape[-2:])).copy()
