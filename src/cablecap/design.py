"""Design by gradients: a robot as a pure function of a flat parameter vector, the metrics'
gradients with respect to it, objectives over a task region and their optimisation.

A :class:`Design` names which numbers of a robot vary (its *parameter groups*) and lays
them out in one flat vector ``x (n,)``:

- ``"platform-attachments"``: every attachment on a moving link, its coordinates in the
  attachment's own frame (the link's joint frame or its centre of mass), m;
- ``"base-attachments"``: every attachment on the base (link 0), world frame, m;
- ``"force-max"``: every cable's upper force bound f_max, N;
- ``"masses"``: every link's mass, kg (its inertia is kept).

Attachments vary on :attr:`Design.axes` only: all three for a spatial robot, the plane of
motion for a planar one (every joint a revolute about one common axis), so a planar design
stays planar. :meth:`Design.robot` maps a concrete ``x`` to a validated :class:`Robot`
(which :func:`cablecap.save` writes); :meth:`Design.traced` maps a traced ``x`` to a robot
whose varied numbers are JAX arrays, so the engine's kernels (which fold a robot's Python
floats as constants while tracing, :mod:`cablecap._soa`) carry them as variables and
``jax.grad`` runs through the dynamics and the facets. Robots with fixed numbers keep
compiling exactly as before: only the varied entries are traced.

Gradients. Every metric here is a minimum over facets (SEACM, eq. 9: the signed distance of
the origin to the facets of A_a(q, 0); the capacity margin, eq. 5; the wrench-closure
margin) or over eigenvalues (kappa, eq. 22). With ``temperature=None`` a metric is the
exact minimum and its gradient the active facet's, correct wherever the minimum is unique.
With a temperature T > 0 the minimum over values v_1..v_K becomes the soft-min

    softmin_T(v) = -T log sum_k exp(-v_k / T),    min(v) - T log K <= softmin_T(v) <= min(v),

a smooth surrogate whose gradient is the softmax(-v/T)-weighted mean of the facets'
gradients: at a tie it tends, as T -> 0, to a convex combination of the tied facets'
gradients, an element of the (Clarke) subdifferential. Its bias is one-sided: it
underestimates the minimum by at most T log K (K the number of valid facets, times the
number of poses for a worst case over a region), and by about T log k when k values tie.

Objectives over a region of poses (:func:`objective`): the worst-case SEACM (a soft-min
over poses and facets), the mean SEACM (mean of the per-pose soft-min), the fraction of
poses with SEACM >= a threshold (smoothed by a logistic function of width T: the hard
fraction's gradient is zero almost everywhere) and the static-workspace fraction (threshold
0, eq. 18). Every objective reports its hard value beside the surrogate.

Optimiser (:func:`optimize`): SciPy's L-BFGS-B on the surrogate, its gradient by JAX, the
parameter boxes as bounds, the temperature lowered in stages (each stage warm-started);
with a force budget (``sum f_max <= budget``, a linear inequality L-BFGS-B cannot take)
SciPy's SLSQP. The design kept is the evaluated one with the best *hard* objective. Why
not optax: a design has tens of parameters and each evaluation is a pass over the whole
region, so evaluations are what costs; a quasi-Newton method with a line search needs far
fewer of them than a first-order optax optimiser, takes the boxes as bounds (optax would
need a projection) and has no learning rate to tune per robot and objective; SciPy is
already a dependency.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np

from . import _soa as s
from . import sets
from ._errors import InputError, SolverError
from ._jax import float64
from ._soa import Mat
from .dynamics import cable_jacobian, force_bounds, mass_and_gravity
from .metrics import accel_set, kappa_kernel
from .model import Attachment, Cable, Link, Robot

Array = jax.Array

#: The parameter groups, in the order their entries appear in the vector.
GROUPS = ("platform-attachments", "base-attachments", "force-max", "masses")

#: The differentiable per-pose metrics of :func:`metric`.
METRICS = ("seacm", "capacity_margin", "wcw_margin", "kappa")

#: The objectives of :func:`objective` (all maximised).
OBJECTIVES = ("worst-seacm", "mean-seacm", "seacm-fraction", "sw-fraction")

ObjectiveName = Literal["worst-seacm", "mean-seacm", "seacm-fraction", "sw-fraction"]

#: Poses per step of the objective's loop over a region: bounds the memory of the
#: reverse pass (its residuals are kept per step), whatever the region's size.
REGION_CHUNK = 2048

_AXES = "xyz"


def _planar_axes(robot: Robot) -> str:
    """The plane of motion of a robot whose joints are all revolutes about one axis, else
    all three axes."""
    rotations = {lk.joint_type.rotations for lk in robot.links}
    translations = {lk.joint_type.translations for lk in robot.links}
    if translations == {()} and len(rotations) == 1:
        (axes,) = rotations
        if len(axes) == 1:
            return "".join(a for a in _AXES if a != axes[0])
    return _AXES


def _vec(values: Sequence[Any]) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def _unchecked[T](template: T, **changes: object) -> T:
    """A copy of a frozen model object with some fields replaced, *without* its validation:
    the replacements are traced JAX values, which the validation (numpy, floats) cannot
    read. Only :meth:`Design.traced` builds these, from a validated template."""
    obj: T = object.__new__(type(template))
    obj.__dict__.update(template.__dict__)
    obj.__dict__.update(changes)
    return obj


#: One entry of the vector: (group, cable or link index, attachment index, axis index).
type Entry = tuple[str, int, int, int]


@dataclass(frozen=True)
class Design:
    """Which numbers of ``robot`` vary, laid out as a flat vector ``x (n,)``.

    Attributes
    ----------
    robot : the original robot (``x0`` is its numbers).
    vary : ``(group, half_width)`` pairs, groups from :data:`GROUPS`: each varied number
        lies in the box ``x0 +- half_width`` (m for attachments, N for ``force-max``, kg
        for ``masses``; forces stay >= f_min, masses > 0).
    axes : the attachment coordinates that vary (``"xyz"``, ``"xz"``, ...); default the
        plane of motion of a planar robot, else all three.
    entries : derived: per vector entry ``(group, cable or link, attachment, axis)`` (-1
        where not applicable), groups in :data:`GROUPS` order, then cables, attachments and
        axes in the robot's order.
    """

    robot: Robot
    vary: tuple[tuple[str, float], ...]
    axes: str | None = None
    entries: tuple[Entry, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        vary = tuple((str(g), float(h)) for g, h in self.vary)
        groups = [g for g, _ in vary]
        for g, h in vary:
            if g not in GROUPS:
                raise InputError(f"unknown parameter group {g!r} (known: {', '.join(GROUPS)})")
            if not (math.isfinite(h) and h > 0):
                raise InputError(f"parameter group {g!r}: half-width must be > 0, got {h}")
        if len(set(groups)) != len(groups):
            raise InputError(f"parameter groups given twice: {groups}")
        if not vary:
            raise InputError(f"a design needs at least one parameter group ({', '.join(GROUPS)})")
        axes = self.axes if self.axes is not None else _planar_axes(self.robot)
        if not axes or any(a not in _AXES for a in axes) or len(set(axes)) != len(axes):
            raise InputError(f"axes must be distinct letters of 'xyz', got {axes!r}")
        if "force-max" in groups and self.robot.force_bounds is not None:
            raise InputError(
                f"robot {self.robot.name!r} has pose-dependent force bounds: "
                "'force-max' cannot vary"
            )
        object.__setattr__(self, "vary", vary)
        axes = "".join(a for a in _AXES if a in axes)
        object.__setattr__(self, "axes", axes)
        entries: list[Entry] = []
        for group in GROUPS:
            if group not in groups:
                continue
            if group in ("platform-attachments", "base-attachments"):
                on_base = group == "base-attachments"
                for c, cable in enumerate(self.robot.cables):
                    for a, att in enumerate(cable.attachments):
                        if (att.link == 0) == on_base:
                            entries += [(group, c, a, _AXES.index(ax)) for ax in axes]
            elif group == "force-max":
                entries += [(group, c, -1, -1) for c in range(self.robot.n_cables)]
            else:
                entries += [(group, k, -1, -1) for k in range(len(self.robot.links))]
        object.__setattr__(self, "entries", tuple(entries))

    @property
    def size(self) -> int:
        """Length n of the parameter vector."""
        return len(self.entries)

    @property
    def labels(self) -> tuple[str, ...]:
        """A name per entry, e.g. ``"cable 1 attachment 2 x"``, ``"cable 3 f_max"``."""
        out = []
        for group, i, a, axis in self.entries:
            if group == "masses":
                out.append(f"link {self.robot.links[i].name} mass")
            elif group == "force-max":
                out.append(f"{self.robot.cables[i].name} f_max")
            else:
                out.append(f"{self.robot.cables[i].name} attachment {a + 1} {_AXES[axis]}")
        return tuple(out)

    @property
    def x0(self) -> np.ndarray:
        """The original robot's numbers, shape (n,)."""
        out = []
        for group, i, a, axis in self.entries:
            if group == "masses":
                out.append(self.robot.links[i].mass)
            elif group == "force-max":
                out.append(self.robot.cables[i].f_max)
            else:
                out.append(self.robot.cables[i].attachments[a].location[axis])
        return np.array(out, dtype=float)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box ``(lower (n,), upper (n,))`` of the vector: ``x0 +- half_width`` per
        group, forces kept >= the cable's f_min and masses > 0."""
        half = dict(self.vary)
        x0 = self.x0
        h = np.array([half[g] for g, *_ in self.entries])
        lower, upper = x0 - h, x0 + h
        for k, (group, i, _, _) in enumerate(self.entries):
            if group == "force-max":
                lower[k] = max(lower[k], self.robot.cables[i].f_min)
            elif group == "masses":
                lower[k] = max(lower[k], 1e-3 * x0[k])
        return lower, upper

    def _fields(
        self, x: Any
    ) -> tuple[dict[tuple[int, int], list[Any]], dict[int, Any], dict[int, Any]]:
        """Per varied attachment its 3 coordinates, per varied cable f_max, per link mass."""
        points: dict[tuple[int, int], list[Any]] = {}
        f_max: dict[int, Any] = {}
        masses: dict[int, Any] = {}
        for k, (group, i, a, axis) in enumerate(self.entries):
            if group == "masses":
                masses[i] = x[k]
            elif group == "force-max":
                f_max[i] = x[k]
            else:
                loc = points.setdefault((i, a), list(self.robot.cables[i].attachments[a].location))
                loc[axis] = x[k]
        return points, f_max, masses

    def _check(self, x: object) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.size,):
            raise InputError(f"design vector: expected shape ({self.size},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("design vector: not finite")
        return arr

    def robot_at(self, x: object) -> Robot:
        """The validated robot of a concrete vector ``x (n,)`` (what :func:`cablecap.save`
        writes); :class:`ModelError` if it is not a valid robot (e.g. coinciding
        attachments)."""
        arr = self._check(x)
        points, f_max, masses = self._fields(arr)
        r = self.robot
        cables = tuple(
            Cable(
                c.name,
                tuple(
                    Attachment(att.link, _vec(points[(ci, a)]), att.reference)
                    if (ci, a) in points
                    else att
                    for a, att in enumerate(c.attachments)
                ),
                c.f_min,
                float(f_max.get(ci, c.f_max)),
            )
            for ci, c in enumerate(r.cables)
        )
        links = tuple(
            Link(
                lk.name,
                lk.joint,
                lk.parent,
                lk.location,
                float(masses.get(k, lk.mass)),
                lk.com,
                lk.inertia,
                lk.q_min,
                lk.q_max,
            )
            for k, lk in enumerate(r.links)
        )
        return Robot(r.name, links, cables, r.gravity, r.force_bounds, r.coordinates, r.periodic)

    def traced(self, x: Array) -> Robot:
        """The robot of a traced vector ``x (n,)``, for use inside ``jit``/``grad`` only:
        its varied numbers are the entries of ``x`` (JAX scalars), the others the original
        floats. Not validated and not hashable: never pass it to the public analyses."""
        points, f_max, masses = self._fields(x)
        r = self.robot
        cables = []
        for ci, c in enumerate(r.cables):
            atts = tuple(
                _unchecked(att, location=tuple(points[(ci, a)])) if (ci, a) in points else att
                for a, att in enumerate(c.attachments)
            )
            changes: dict[str, object] = {"attachments": atts}
            if ci in f_max:
                changes["f_max"] = f_max[ci]
            cables.append(_unchecked(c, **changes))
        links = tuple(
            _unchecked(lk, mass=masses[k]) if k in masses else lk for k, lk in enumerate(r.links)
        )
        return _unchecked(r, links=links, cables=tuple(cables))


def design(
    robot: Robot, vary: Mapping[str, float] | Sequence[tuple[str, float]], axes: str | None = None
) -> Design:
    """A :class:`Design` of ``robot`` varying the groups of ``vary`` (group -> half-width)."""
    pairs = tuple(vary.items()) if isinstance(vary, Mapping) else tuple(vary)
    return Design(robot, pairs, axes)


# ---------------------------------------------------------------------------------------------
# Differentiable per-pose metrics, batch last: q (d, B)
# ---------------------------------------------------------------------------------------------


def _first(x: Array) -> Array:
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
    gens, lo, hi, centre, _, _ = accel_set(robot, q)
    like = q[0]
    g = _first(s.stack_mat(gens, like))  # (B, d, m)
    low, high = _first(jnp.stack(lo)), _first(jnp.stack(hi))
    c = _first(s.stack(centre, like))
    normals, valid = sets.cross_normals(g * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    return _facet_slacks(normals, valid, g, low, high, c, None)


def _capacity_facets(robot: Robot, q: Array, wrenches: Array) -> tuple[Array, Array]:
    """Slack of every desired wrench vertex ``wrenches (P, d)`` to every facet of
    W_a(q) = {-L^T f} (eq. 3), as :func:`cablecap.metrics.capacity_margin` (eq. 5):
    ``(B, 2C P)``."""
    qs = list(q)
    like = qs[0]
    _, jac = cable_jacobian(robot, qs)
    lo, hi = force_bounds(robot, qs)
    gens = -jnp.swapaxes(_first(s.stack_mat(jac, like)), -1, -2)  # (B, d, m)
    low, high = _first(jnp.stack(lo)), _first(jnp.stack(hi))
    normals, valid = sets.cross_normals(gens * (high - low)[:, None, :], sets.DEFAULT_RTOL)
    points = jnp.broadcast_to(wrenches, (gens.shape[0], *wrenches.shape))
    centre = jnp.zeros(gens.shape[:-1], gens.dtype)
    return _facet_slacks(normals, valid, gens, low, high, centre, points)


def _wcw_facets(robot: Robot, q: Array) -> tuple[Array, Array]:
    """The wrench-closure margins sum_i max(0, +-n.g_i) of {G f : 0 <= f <= 1} over the
    facets ``+-n`` of A_a(q, 0) (as :func:`cablecap.metrics.wrench_closure` decides):
    ``(B, 2C)``; > 0 at every facet iff the cables positively span R^d."""
    gens, _, _, _, _, _ = accel_set(robot, q)
    like = q[0]
    g = _first(s.stack_mat(gens, like))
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


def _softmin(
    values: Array, valid: Array, temperature: Array | float | None, axis: int | None = -1
) -> Array:
    """min over ``axis`` of the valid values, or their soft-min at ``temperature``."""
    masked = jnp.where(valid, values, jnp.inf)
    if temperature is None:
        return jnp.min(masked, axis=axis)
    return -temperature * jax.nn.logsumexp(-masked / temperature, axis=axis)


def _per_pose(
    robot: Robot, q: Array, name: str, temperature: float | None, wrenches: Array | None
) -> Array:
    """The metric ``name`` at poses ``q (d, B)``: ``(B,)``."""
    if name != "kappa":
        return _softmin(*_facets_of(robot, q, name, wrenches), temperature)
    low = s.cholesky(mass_and_gravity(robot, list(q))[0])
    return kappa_kernel(robot, q, low, radius=_eig_radius)


def _design_and_poses(d: Design, x: Any, q: Any) -> tuple[Robot, Array, tuple[int, ...]]:
    """The robot of ``x`` ((n,), or (..., n): a design per pose) and the poses ``q (..., d)``
    batch last ``(d, B)``; also the batch shape."""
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
    if xa.ndim > 1:
        # One design per pose: the robot's numbers become arrays over the batch, and every
        # kernel, elementwise over the batch (cablecap._soa), gives each pose its own robot.
        xa = xa.reshape(-1, d.size).T
    return d.traced(xa), qa.reshape(-1, qa.shape[-1]).T, batch


@float64
def metric(
    d: Design,
    x: Any,
    q: Any,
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
    wrenches = _wrenches(d, name, desired_wrenches)
    robot, flat, batch = _design_and_poses(d, x, q)
    return _per_pose(robot, flat, name, temperature, wrenches).reshape(batch)


def _facets_of(robot: Robot, q: Array, name: str, wrenches: Array | None) -> tuple[Array, Array]:
    if name == "seacm":
        return _seacm_facets(robot, q)
    if name == "wcw_margin":
        return _wcw_facets(robot, q)
    assert wrenches is not None
    return _capacity_facets(robot, q, wrenches)


def _wrenches(d: Design, name: str, desired_wrenches: Any) -> Array | None:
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
    d: Design, x: Any, q: Any, name: str = "seacm", desired_wrenches: Any = None
) -> tuple[Array, Array]:
    """Every facet's value of a minimum-over-facets metric (``"seacm"``: the slack of the
    origin to every facet ``+-n`` of A_a(q, 0); ``"capacity_margin"``: of every desired
    wrench vertex to every facet of W_a; ``"wcw_margin"``), for the robot of ``x`` ((n,)
    or (..., n), as in :func:`metric`) at poses ``q (..., d)``: ``(values (..., K),
    valid (..., K))`` (invalid rows: degenerate subsets); the metric is the minimum of the
    valid values."""
    if name not in METRICS or name == "kappa":
        raise InputError(f"facets: {name!r} is not one of seacm, capacity_margin, wcw_margin")
    wrenches = _wrenches(d, name, desired_wrenches)
    robot, flat, batch = _design_and_poses(d, x, q)
    values, valid = _facets_of(robot, flat, name, wrenches)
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
        return _softmin(values, valid, None), _softmin(values, valid, temperature)

    hard, soft = jax.lax.map(chunk, qs)  # (K, C) each
    real = weight > 0
    count = jnp.sum(weight)
    if kind == "worst-seacm":
        # softmin over poses of the per-pose softmins = one softmin over every (pose, facet).
        return _softmin(soft, real, temperature, axis=None), jnp.min(jnp.where(real, hard, jnp.inf))
    if kind == "mean-seacm":
        return jnp.sum(weight * soft) / count, jnp.sum(weight * hard) / count
    inside = jax.nn.sigmoid((soft - threshold) / temperature)
    return jnp.sum(weight * inside) / count, jnp.sum(weight * (hard >= threshold)) / count


def _per_pose_kernel(d: Design, x: Array, qs: Array) -> Array:
    robot = d.traced(x)
    return jax.lax.map(lambda q: _softmin(*_seacm_facets(robot, q), None), qs)


@functools.cache
def _compiled_region(d: Design, kind: str, threshold: float) -> Callable[..., Any]:
    """The jitted surrogate, exact objective and gradient: one per (design, objective), its
    shapes (the region's chunks) and the temperature traced, so regions of one size and
    every temperature stage share a compilation."""
    kernel = functools.partial(_region_kernel, d, kind, threshold)
    return jax.jit(jax.value_and_grad(kernel, has_aux=True))


@functools.cache
def _compiled_poses(d: Design) -> Callable[..., Any]:
    """The jitted exact SEACM over a region's chunks, one per design."""
    return jax.jit(functools.partial(_per_pose_kernel, d))


@dataclass(frozen=True)
class RegionObjective:
    """An objective over a region of poses, to maximise (see :func:`objective`).

    Attributes
    ----------
    design : the design.
    kind : one of :data:`OBJECTIVES`.
    poses : array, shape (N, d) — the region.
    threshold : the SEACM threshold of ``"seacm-fraction"`` (0 for ``"sw-fraction"``).
    """

    design: Design
    kind: str
    poses: np.ndarray
    threshold: float = 0.0
    _chunked: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.poses.shape[0]
        size = min(REGION_CHUNK, 1 << max(0, n - 1).bit_length())
        steps = -(-n // size)
        padded = np.concatenate([self.poses, np.repeat(self.poses[:1], steps * size - n, 0)])
        qs = np.ascontiguousarray(padded.reshape(steps, size, -1).transpose(0, 2, 1))
        weight = (np.arange(steps * size) < n).astype(float).reshape(steps, size)
        object.__setattr__(self, "_chunked", (qs, weight))

    @float64
    def surrogate(self, x: object, temperature: float) -> tuple[float, np.ndarray, float]:
        """``(surrogate value, its gradient (n,), hard value)`` at the design vector ``x``."""
        qs, weight = self._chunked
        (soft, hard), grad = _compiled_region(self.design, self.kind, self.threshold)(
            jnp.asarray(x, jnp.float64), qs, weight, jnp.float64(temperature)
        )
        return float(soft), np.asarray(grad), float(hard)

    @float64
    def seacm(self, x: object) -> np.ndarray:
        """The exact SEACM at every pose of the region, shape (N,)."""
        qs, _ = self._chunked
        out = np.asarray(_compiled_poses(self.design)(jnp.asarray(x, jnp.float64), qs))
        return out.reshape(-1)[: self.poses.shape[0]]

    def hard(self, x: object) -> float:
        """The exact (hard-min, indicator) objective at ``x``."""
        return reduce_objective(self.kind, self.seacm(x), self.threshold)


def reduce_objective(kind: str, seacm_values: np.ndarray, threshold: float = 0.0) -> float:
    """The exact objective ``kind`` of SEACM values over a region ``(N,)``: their minimum,
    mean, or the fraction >= ``threshold`` (0 for ``"sw-fraction"``, eq. 18)."""
    v = np.asarray(seacm_values, dtype=float).reshape(-1)
    if kind == "worst-seacm":
        return float(np.min(v))
    if kind == "mean-seacm":
        return float(np.mean(v))
    return float(np.mean(v >= (0.0 if kind == "sw-fraction" else threshold)))


def objective(
    d: Design, region: object, kind: str = "worst-seacm", threshold: float = 0.0
) -> RegionObjective:
    """An objective over ``region`` (poses ``(..., d)``, or a :class:`cablecap.Grid`).

    ``kind``: ``"worst-seacm"`` (min over the poses), ``"mean-seacm"``, ``"seacm-fraction"``
    (fraction of poses with SEACM >= ``threshold``) or ``"sw-fraction"`` (threshold 0: the
    static-workspace fraction, eq. 18). Its :meth:`~RegionObjective.surrogate` at a
    temperature T is the smooth version (soft-min over facets and poses; a logistic step of
    width T for the fractions), its :meth:`~RegionObjective.hard` the exact value.
    """
    if kind not in OBJECTIVES:
        raise InputError(f"unknown objective {kind!r} (known: {', '.join(OBJECTIVES)})")
    points = region.points() if hasattr(region, "points") else region
    poses = np.asarray(points, dtype=float)
    if poses.ndim == 0 or poses.shape[-1] != d.robot.dof:
        raise InputError(f"region: poses must have shape (..., {d.robot.dof}), got {poses.shape}")
    poses = poses.reshape(-1, d.robot.dof)
    if poses.shape[0] == 0 or not np.all(np.isfinite(poses)):
        raise InputError("region: needs at least one pose, all finite")
    if not math.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {threshold}")
    if kind == "sw-fraction":
        threshold = 0.0
    return RegionObjective(d, kind, poses, float(threshold))


@dataclass(frozen=True)
class Step:
    """One evaluation of the optimiser: ``hard`` and ``surrogate`` objective values at
    ``temperature``."""

    hard: float
    surrogate: float
    temperature: float


@dataclass(frozen=True)
class DesignResult:
    """The outcome of :func:`optimize`.

    Attributes
    ----------
    x : array, shape (n,) — the best design found (best hard objective evaluated).
    robot : its validated robot.
    before, after : the hard objective at ``x0`` and at ``x``.
    history : every evaluation, in order.
    temperatures : the temperature of each stage.
    message : the last stage's optimiser message.
    """

    x: np.ndarray
    robot: Robot
    before: float
    after: float
    history: tuple[Step, ...]
    temperatures: tuple[float, ...]
    message: str


def default_temperatures(obj: RegionObjective, x: object) -> tuple[float, ...]:
    """Three stages, each a third of the last, starting from a tenth of the SEACM scale of
    the region at ``x`` (the worst case's magnitude for ``"worst-seacm"``, the median
    |SEACM| otherwise): wide enough that the first stage sees many poses' facets, narrow
    enough at the end that the surrogate's bias (<= T log K) is a small part of it."""
    values = obj.seacm(x)
    finite = np.abs(values[np.isfinite(values)])
    scale = float(np.median(finite)) if finite.size else 1.0
    if obj.kind == "worst-seacm" and finite.size:
        scale = max(float(abs(np.min(values))), 1e-3 * scale)
    scale = scale if scale > 0 else 1.0
    return tuple(0.1 * scale / 3**k for k in range(3))


def optimize(
    obj: RegionObjective,
    x0: object = None,
    temperatures: Sequence[float] | None = None,
    max_iter: int = 40,
    force_budget: float | None = None,
) -> DesignResult:
    """Maximise ``obj`` over the design's box by SciPy's L-BFGS-B on the surrogate, one
    run per temperature (warm-started), gradients by JAX; with ``force_budget`` (N, sum of
    the varied f_max <= budget) SLSQP, which takes the linear inequality.

    Parameters
    ----------
    obj : the objective (:func:`objective`).
    x0 : array, shape (n,) — the start (default: the robot's own numbers).
    temperatures : the surrogate's temperature per stage (default
        :func:`default_temperatures`).
    max_iter : optimiser iterations per stage.
    force_budget : the total of the varied f_max, N (needs the ``force-max`` group).

    Returns
    -------
    DesignResult; :class:`SolverError` if no evaluation gave a finite objective.
    """
    import scipy.optimize

    d = obj.design
    lower, upper = d.bounds
    start = d.x0 if x0 is None else d._check(x0)
    start = np.clip(start, lower, upper)
    stages = tuple(float(t) for t in (temperatures or default_temperatures(obj, start)))
    if not stages or not all(math.isfinite(t) and t > 0 for t in stages):
        raise InputError(f"temperatures must be positive, got {stages}")
    forces = np.array([g == "force-max" for g, *_ in d.entries])
    constraints: list[dict[str, Any]] = []
    if force_budget is not None:
        if not forces.any():
            raise InputError("force_budget needs the 'force-max' parameter group")
        if start[forces].sum() > force_budget:
            raise InputError(
                f"force budget {force_budget} N is below the start's total {start[forces].sum()} N"
            )
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: force_budget - x[forces].sum(),
                "jac": lambda x: -forces.astype(float),
            }
        )
    history: list[Step] = []
    best = (-math.inf, start)
    before = obj.hard(start)
    message = ""
    x = start
    for temperature in stages:

        def fun(v: np.ndarray, t: float = temperature) -> tuple[float, np.ndarray]:
            nonlocal best
            soft, grad, hard = obj.surrogate(v, t)
            history.append(Step(hard, soft, t))
            if math.isfinite(hard) and hard > best[0]:
                best = (hard, np.array(v))
            if not math.isfinite(soft):  # a pose without a valid facet: step back
                return math.inf, np.zeros_like(v)
            return -soft, -grad

        result = scipy.optimize.minimize(
            fun,
            x,
            jac=True,
            method="SLSQP" if constraints else "L-BFGS-B",
            bounds=list(zip(lower, upper, strict=True)),
            constraints=constraints,
            options={"maxiter": max_iter},
        )
        x = np.clip(result.x, lower, upper)
        message = str(result.message)
    if not math.isfinite(best[0]):
        raise SolverError(f"design optimisation ({obj.kind}): no finite objective was evaluated")
    x_best = best[1]
    robot = d.robot_at(x_best)
    return DesignResult(x_best, robot, before, obj.hard(x_best), tuple(history), stages, message)
