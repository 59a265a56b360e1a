"""Closed-loop tracking: a planned motion run on a robot that is not quite the model.

:func:`track` simulates a controller following a time-optimal motion
(:class:`cablecap.timeopt.TimeOptimal`) on a *plant*, the robot itself or a perturbed copy
(:func:`perturbed`: link masses and inertias, base anchors), while the controller only
knows the nominal model. The plant moves by eq. (1),

    M_p(q) qdd + C_p(q, qdot) + G_p(q) = -L_p(q)^T f,

under the forces f the controller commands. The controller measures the cable lengths
``l_p(q) + n`` (noise n of standard deviation ``noise`` per cable, drawn once per control
step, seeded) and the joint speeds qdot (without noise), and estimates the pose
``q_hat`` from the lengths by :func:`cablecap.forward_kinematics` on the nominal model,
warm-started at its previous estimate (so an anchor error biases the estimate, as on a
real robot). Two controllers (:data:`CONTROLLERS`):

- ``"computed_torque"``: the desired acceleration
  ``qdd_ref + Kd (qdot_ref - qdot) + Kp (q_ref - q_hat)``, and the nominal model's forces
  for it: the least-norm tensions (:func:`cablecap.tensions`) where the available wrench
  set W holds the needed wrench, else the bounded least-squares forces (saturated at the
  bounds, :func:`cablecap.tension_distribution.actuation_for`). With the exact model and
  no noise the error obeys ``e'' + Kd e' + Kp e = 0`` wherever the forces stay within
  their bounds.
- ``"length_pd"``: the reference motion's feed-forward tensions (nominal model: the
  improved closed form of :mod:`cablecap.tension_distribution`, which keeps forces off
  their bounds so that the PD can act both ways; the least-norm or bounded least-squares
  forces where it finds none) plus a PD on the cable lengths,
  ``f = f_ff + K_l (l(q_hat) - l_ref) + D_l (L(q_hat) qdot - L(q_ref) qdot_ref)``,
  clipped to the force bounds. The length error is taken on the lengths of the fitted
  pose: with more cables than coordinates the noisy lengths are inconsistent, and their
  least-squares fit keeps the cables from pulling against each other's noise.

The plant is integrated by the classic Runge-Kutta scheme with the controller re-evaluated
at every stage (a continuous controller, as in :func:`cablecap.simulate`): an exact-model
run then follows the reference to the integrator's tolerance (a controller held over each
step would add an error of the order of the step). The steps are at most ``dt`` long and
aligned with the reference's grid times, where its acceleration jumps, so that RK4 never
straddles a jump.

:func:`robustness` repeats :func:`track` over random perturbations, for the time-optimal
motion and for the conservative eq. (21) profile on the same path
(:func:`cablecap.motion.conservative_motion`), under the same perturbations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from . import _choices
from ._curve import fold
from ._errors import InputError
from ._progress import Progress, tell
from .kinematics import forward_kinematics
from .model import Attachment, Robot
from .motion import conservative_motion
from .multibody import dynamics
from .tension_distribution import actuation_for, tensions
from .timeopt import State, TimeOptimal

__all__ = [
    "CONTROLLERS",
    "DEFAULT_DT",
    "SLACK_N",
    "Gains",
    "perturbed",
    "robustness",
    "track",
]

#: The controllers :func:`track` knows (declared JAX-free, for the command line).
CONTROLLERS = _choices.CONTROLLERS

#: The longest integration (and control) step, s: a 1 kHz controller.
DEFAULT_DT = 1e-3

#: A cable carrying at most this force (N) is slack.
SLACK_N = 1e-6

#: A force within this fraction of its range ``f_max - f_min`` of a bound is at the bound.
BOUND_RTOL = 1e-9


@dataclass(frozen=True)
class Gains:
    """The controllers' gains (defaults: a critically damped joint loop at 20 rad/s, and a
    length loop of 5 kN/m).

    Attributes
    ----------
    kp : float — computed torque's position gain Kp, 1/s^2 (applied to every coordinate).
    kd : float — computed torque's speed gain Kd, 1/s.
    length_kp : float — the length PD's stiffness, N/m (per cable).
    length_kd : float — the length PD's damping, N s/m (per cable).
    """

    kp: float = 400.0
    kd: float = 40.0
    length_kp: float = 5000.0
    length_kd: float = 100.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "length_kp", "length_kd"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise InputError(f"Gains.{name}: expected a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"Gains.{name}: expected a finite gain >= 0, got {value!r}")
            object.__setattr__(self, name, float(value))


def _fraction(value: object, name: str, below: float | None = None) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (below is not None and x >= below):
        limit = f" and < {below}" if below is not None else ""
        raise InputError(f"{name}: expected a finite number >= 0{limit}, got {value!r}")
    return x


def _plane(robot: Robot) -> np.ndarray:
    """The world axes ``(k, 3)`` the robot's geometry spans: those along which some link
    location, centre of mass or attachment point is off zero (x and z for the paper's
    planar robot, modelled in XZ); all three if none is."""
    points = [lk.location for lk in robot.links] + [lk.com for lk in robot.links]
    points += [a.location for c in robot.cables for a in c.attachments]
    used = np.any(np.abs(np.asarray(points, dtype=float)) > 0, axis=0)
    if not used.any():
        used[:] = True
    return np.eye(3)[used]


def perturbed(
    robot: Robot, *, mass: float = 0.0, anchors: float = 0.0, com: float = 0.0, seed: int = 0
) -> Robot:
    """A copy of the robot with model errors, for a plant that is not the model.

    Each link's mass and inertia are scaled by one factor ``1 + mass u`` (u uniform in
    [-1, 1], drawn per link: the radius of gyration is kept), and each base attachment
    point of a cable is moved by exactly ``anchors`` metres in a uniformly random direction
    within the axes the robot's geometry spans (the plane of a planar robot), and each
    link's centre of mass by exactly ``com`` metres in a random direction within the same
    axes (of the link frame); attachment points given relative to the centre of mass are
    re-expressed so that they stay where they are on the link: a centre-of-mass error
    changes the dynamics, not the cables' geometry. Pulleys and force bounds stay.
    Deterministic in ``seed`` (the mass and anchor errors do not depend on ``com``);
    ``mass=0, anchors=0, com=0`` gives an equal robot.

    Parameters
    ----------
    robot : the nominal robot.
    mass : relative mass error, in [0, 1) (0.05 for 5 %).
    anchors : anchor displacement, m, >= 0.
    com : centre-of-mass displacement of every link, m, >= 0.
    seed : the random seed.

    Returns
    -------
    Robot, named ``"<name> (perturbed)"``.

    Raises
    ------
    InputError : a mass error outside [0, 1), a negative or non-finite anchor or
        centre-of-mass error.
    """
    rel = _fraction(mass, "mass", below=1.0)
    shift = _fraction(anchors, "anchors")
    com_shift = _fraction(com, "com")
    rng = np.random.default_rng(seed)
    factors = 1.0 + rel * rng.uniform(-1.0, 1.0, len(robot.links))
    links = tuple(
        replace(
            lk,
            mass=lk.mass * float(k),
            inertia=tuple(tuple(float(k) * x for x in row) for row in lk.inertia),  # type: ignore[arg-type]
        )
        for lk, k in zip(robot.links, factors, strict=True)
    )
    axes = _plane(robot)
    cables = []
    for cable in robot.cables:
        atts = []
        for a in cable.attachments:
            if a.link == 0:
                u = rng.standard_normal(len(axes)) @ axes
                step = shift * u / np.linalg.norm(u)
                location = tuple(float(x) for x in np.asarray(a.location) + step)
                a = Attachment(0, location, a.reference)  # type: ignore[arg-type]
            atts.append(a)
        cables.append(replace(cable, attachments=tuple(atts)))
    # Drawn last, so that the mass and anchor errors of a seed do not depend on ``com``.
    moves = []
    for _ in robot.links:
        u = rng.standard_normal(len(axes)) @ axes
        moves.append(com_shift * u / np.linalg.norm(u))
    links = tuple(
        replace(lk, com=tuple(float(x) for x in np.asarray(lk.com) + move))  # type: ignore[arg-type]
        for lk, move in zip(links, moves, strict=True)
    )

    def kept(a: Attachment) -> Attachment:
        # A point given relative to the centre of mass moves with it unless re-expressed.
        if a.link == 0 or a.reference != "com":
            return a
        location = tuple(float(x) for x in np.asarray(a.location) - moves[a.link - 1])
        return Attachment(a.link, location, a.reference)  # type: ignore[arg-type]

    cables = [replace(c, attachments=tuple(kept(a) for a in c.attachments)) for c in cables]
    springs = tuple(
        replace(sp, attachments=tuple(kept(a) for a in sp.attachments)) for sp in robot.springs
    )
    return replace(
        robot,
        name=f"{robot.name} (perturbed)",
        links=links,
        cables=tuple(cables),
        springs=springs,
    )


def _schedule(ref: TimeOptimal, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Step start times ``(K + 1,)`` and the reference step of each step ``(K,)``: each
    step of the reference's grid cut into equal steps of at most ``dt``."""
    spans = np.diff(ref.t)
    if not np.all(np.isfinite(spans)):
        k = int(np.flatnonzero(~np.isfinite(spans))[0])
        raise InputError(
            f"track: the trajectory stalls at s = {ref.s[k]:.6g} (infinite time): it cannot "
            "be followed in time"
        )
    parts = np.maximum(1, np.ceil(spans / dt - 1e-9).astype(int))
    times = [ref.t[:1]]
    for i, k in enumerate(parts):
        times.append(ref.t[i] + spans[i] * np.arange(1, k + 1) / k)
    return np.concatenate(times), np.repeat(np.arange(spans.size), parts)


def _allocate(
    robot: Robot, q: np.ndarray, qdot: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The nominal model's forces ``(n, m)`` for accelerations ``(n, d)``: least-norm where
    W holds the wrench, bounded least squares (saturated) elsewhere; and where it did not
    (``(n,)`` bool)."""
    got = tensions(robot, q, qdot, qdd)
    forces = got.forces.copy()
    short = ~got.feasible
    if short.any():
        forces[short] = actuation_for(robot, q[short], qdot[short], qdd[short])[0]
    return forces, short


def _check(robot: Robot, plant: Robot, trajectory: object, controller: str) -> None:
    if not isinstance(trajectory, TimeOptimal):
        raise InputError(
            f"track: trajectory must be a TimeOptimal (cablecap.time_optimal), got "
            f"{type(trajectory).__name__}"
        )
    if controller not in CONTROLLERS:
        raise InputError(
            f"track: controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}"
        )
    for name, r in (("robot", robot), ("plant", plant)):
        if not isinstance(r, Robot):
            raise InputError(f"track: {name} must be a Robot, got {type(r).__name__}")
        if r.joint_actuators:
            raise InputError(
                f"track: {name} {r.name!r} is a hybrid robot (joint actuators): tracking "
                "drives cables only"
            )
    if (plant.dof, plant.n_cables) != (robot.dof, robot.n_cables):
        raise InputError(
            f"track: plant {plant.name!r} has {plant.dof} coordinates and {plant.n_cables} "
            f"cables, the robot {robot.dof} and {robot.n_cables}"
        )
    if trajectory.q.shape[-1] != robot.dof:
        raise InputError(
            f"track: the trajectory has {trajectory.q.shape[-1]} coordinates, "
            f"{robot.name!r} {robot.dof}"
        )


def track(
    robot: Robot,
    trajectory: TimeOptimal,
    *,
    controller: str = "computed_torque",
    plant: Robot | None = None,
    noise: float = 0.0,
    gains: Gains | None = None,
    dt: float = DEFAULT_DT,
    seed: int = 0,
    q0: ArrayLike | None = None,
    progress: Progress | None = None,
) -> xr.Dataset:
    """Follow a time-optimal motion in closed loop (the module docstring has the model).

    Parameters
    ----------
    robot : the nominal robot: the controller's model.
    trajectory : the reference, :func:`cablecap.time_optimal`'s result for ``robot``.
    controller : one of :data:`CONTROLLERS`.
    plant : the robot that moves (e.g. :func:`perturbed`); default ``robot``.
    noise : standard deviation of the length measurement noise, m.
    gains : the gains (default :class:`Gains`'s).
    dt : the longest step, s (the control period).
    seed : the noise's random seed.
    q0 : array, shape (d,), optional — the start pose (default the reference's; the
        start speed is always the reference's). The pose estimate starts there.
    progress : called as ``progress("steps", done, total)``.

    Returns
    -------
    xarray.Dataset
        Over ``time`` (K + 1), ``coordinate`` (d) and ``cable`` (m): ``q``, ``qdot``,
        ``q_ref``, ``qdot_ref``, ``q_est`` (the pose estimate), ``error``
        (``q - q_ref``, periodic coordinates wrapped), ``error_norm`` (its 2-norm),
        ``forces`` (the commanded forces, N), ``f_min``, ``f_max`` (the nominal bounds at
        the estimate), ``at_bound`` (a force within :data:`BOUND_RTOL` of a bound),
        ``slack`` (force at most :data:`SLACK_N`), ``saturated`` (the controller asked for
        more than the bounds allow: the wrench outside W, or a force clipped), with
        ``units`` attributes; attributes ``controller``, ``robot``, ``plant``, ``noise_m``,
        the gains, ``max_error`` and ``final_error``.

    Raises
    ------
    InputError : a trajectory that is not a TimeOptimal or that stalls, an unknown
        controller, a hybrid robot, a plant of another shape, a bad noise, dt or q0.
    """
    plant = robot if plant is None else plant
    _check(robot, plant, trajectory, controller)
    sigma = _fraction(noise, "noise")
    h_max = _fraction(dt, "dt")
    if h_max <= 0:
        raise InputError(f"dt: expected a step > 0 s, got {dt!r}")
    gains = Gains() if gains is None else gains
    if not isinstance(gains, Gains):
        raise InputError(f"gains: expected a cablecap.tracking.Gains, got {type(gains).__name__}")
    d, m = robot.dof, robot.n_cables
    periodic = np.asarray(robot.periodic)
    times, index = _schedule(trajectory, h_max)
    steps = index.size
    h = np.diff(times)
    # The reference at every stage's time: step start, midpoint, step end (its own piece).
    stage_t = np.stack([times[:-1], times[:-1] + 0.5 * h, times[1:]], axis=1)
    ref = trajectory.at(stage_t, np.repeat(index[:, None], 3, axis=1))
    if q0 is None:
        start = np.array(ref.q[0, 0])
    else:
        try:
            start = np.asarray(q0, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"q0: expected a ({d},) pose, got {q0!r:.80}") from None
        if start.shape != (d,) or not np.all(np.isfinite(start)):
            raise InputError(f"q0: expected a finite ({d},) pose, got {np.shape(q0)}")
    flat = State(*(x.reshape(-1, d) for x in ref))
    if controller == "length_pd":
        # Pott's improved closed form keeps the forces off their bounds where it can, so
        # that the PD acts both ways (the least-norm forces leave cables at f_min).
        got = tensions(robot, flat.q, flat.qdot, flat.qddot, method="improved_closed_form")
        ff = got.forces.copy()
        if not got.feasible.all():
            miss = ~got.feasible
            ff[miss] = _allocate(robot, flat.q[miss], flat.qdot[miss], flat.qddot[miss])[0]
        ref_dyn = dynamics(robot, flat.q)
        l_ref = ref_dyn.lengths.reshape(steps, 3, m)
        ldot_ref = np.einsum("nmd,nd->nm", ref_dyn.L, flat.qdot).reshape(steps, 3, m)
        ff = ff.reshape(steps, 3, m)
    rng = np.random.default_rng(seed)
    estimate = start.copy()

    def wrap(x: np.ndarray) -> np.ndarray:
        return np.where(periodic, (x + np.pi) % (2 * np.pi) - np.pi, x)

    def control(
        k: int, s: int, q: np.ndarray, v: np.ndarray, n_k: np.ndarray
    ) -> tuple[np.ndarray, bool, np.ndarray, np.ndarray]:
        """Forces (m,), saturation, the pose estimate and the plant's acceleration (d,)."""
        nonlocal estimate
        dyn_p = dynamics(plant, q[None])
        measured = dyn_p.lengths[0] + n_k
        estimate = forward_kinematics(robot, measured, estimate).q
        if controller == "computed_torque":
            want = (
                ref.qddot[k, s]
                + gains.kd * (ref.qdot[k, s] - v)
                + gains.kp * wrap(ref.q[k, s] - estimate)
            )
            f, short = _allocate(robot, estimate[None], v[None], want[None])
            f, saturated = f[0], bool(short[0])
        else:
            nom = dynamics(robot, estimate[None])
            raw = (
                ff[k, s]
                + gains.length_kp * (nom.lengths[0] - l_ref[k, s])
                + gains.length_kd * (nom.L[0] @ v - ldot_ref[k, s])
            )
            lo, hi = nom.f_min[0], nom.f_max[0]
            f = np.clip(raw, lo, hi)
            saturated = bool(np.any(np.abs(raw - f) > BOUND_RTOL * (hi - lo)))
        rhs = -dyn_p.L[0].T @ f - dyn_p.coriolis(v[None])[0] - dyn_p.G[0]
        return f, saturated, estimate.copy(), np.linalg.solve(dyn_p.M[0], rhs)

    q, v = start.copy(), np.array(ref.qdot[0, 0])
    qs, vs, fs, sats, ests = [q.copy()], [v.copy()], [], [], []
    tell(progress, "steps", 0, steps)
    for k in range(steps):
        n_k = sigma * rng.standard_normal(m) if sigma > 0 else np.zeros(m)
        hk = h[k]
        f, sat, est, a1 = control(k, 0, q, v, n_k)
        fs.append(f)
        sats.append(sat)
        ests.append(est)
        v2 = v + 0.5 * hk * a1
        a2 = control(k, 1, q + 0.5 * hk * v, v2, n_k)[3]
        v3 = v + 0.5 * hk * a2
        a3 = control(k, 1, q + 0.5 * hk * v2, v3, n_k)[3]
        v4 = v + hk * a3
        a4 = control(k, 2, q + hk * v3, v4, n_k)[3]
        q = q + hk / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + hk / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        qs.append(q.copy())
        vs.append(v.copy())
        tell(progress, "steps", k + 1, steps)
    # The forces at the end: the controller at the last state (its last stage's reference).
    n_k = sigma * rng.standard_normal(m) if sigma > 0 else np.zeros(m)
    f, sat, est, _ = control(steps - 1, 2, q, v, n_k)
    fs.append(f)
    sats.append(sat)
    ests.append(est)
    q_ref = np.concatenate([ref.q[:, 0], ref.q[-1:, 2]])
    qdot_ref = np.concatenate([ref.qdot[:, 0], ref.qdot[-1:, 2]])
    return _dataset(
        robot,
        plant,
        controller,
        gains,
        sigma,
        times,
        np.stack(qs),
        np.stack(vs),
        q_ref,
        qdot_ref,
        np.stack(ests),
        np.stack(fs),
        np.array(sats),
    )


def _dataset(
    robot: Robot,
    plant: Robot,
    controller: str,
    gains: Gains,
    sigma: float,
    times: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    q_ref: np.ndarray,
    qdot_ref: np.ndarray,
    q_est: np.ndarray,
    forces: np.ndarray,
    saturated: np.ndarray,
) -> xr.Dataset:
    error = fold(q - q_ref, robot.periodic)
    norm = np.linalg.norm(error, axis=1)
    bounds = dynamics(robot, q_est)
    span = bounds.f_max - bounds.f_min
    at_bound = (np.abs(forces - bounds.f_min) <= BOUND_RTOL * span) | (
        np.abs(bounds.f_max - forces) <= BOUND_RTOL * span
    )
    units = set(robot.units)
    joint = robot.units[0] if len(units) == 1 else "m or rad (see coordinate_units)"
    T, TQ, TC = ("time",), ("time", "coordinate"), ("time", "cable")

    def var(dims: tuple[str, ...], values: Any, unit: str, name: str) -> Any:
        return (dims, np.asarray(values), {"units": unit, "long_name": name})

    return xr.Dataset(
        {
            "q": var(TQ, fold(q, robot.periodic), joint, "pose (plant)"),
            "qdot": var(TQ, qdot, f"{joint}/s", "joint speed (plant)"),
            "q_ref": var(TQ, q_ref, joint, "reference pose"),
            "qdot_ref": var(TQ, qdot_ref, f"{joint}/s", "reference joint speed"),
            "q_est": var(TQ, fold(q_est, robot.periodic), joint, "pose estimate (lengths)"),
            "error": var(TQ, error, joint, "tracking error q - q_ref"),
            "error_norm": var(T, norm, joint, "||q - q_ref||"),
            "forces": var(TC, forces, "N", "commanded cable forces"),
            "f_min": var(TC, bounds.f_min, "N", "lower cable force bound"),
            "f_max": var(TC, bounds.f_max, "N", "upper cable force bound"),
            "at_bound": var(TC, at_bound, "1", "force at a bound"),
            "slack": var(TC, forces <= SLACK_N, "1", "slack cable (no tension)"),
            "saturated": var(T, saturated, "1", "the controller asked for more than W"),
        },
        coords={
            "time": ("time", times, {"units": "s", "long_name": "time"}),
            "coordinate": list(robot.coordinates),
            "coordinate_units": ("coordinate", list(robot.units)),
            "cable": [c.name for c in robot.cables],
        },
        attrs={
            "robot": robot.name,
            "plant": plant.name,
            "controller": controller,
            "noise_m": sigma,
            "kp_per_s2": gains.kp,
            "kd_per_s": gains.kd,
            "length_kp_N_per_m": gains.length_kp,
            "length_kd_N_s_per_m": gains.length_kd,
            "max_error": float(norm.max()),
            "final_error": float(norm[-1]),
            "duration_s": float(times[-1]),
        },
    )


def robustness(
    robot: Robot,
    trajectory: TimeOptimal,
    *,
    runs: int = 8,
    mass: float = 0.05,
    anchors: float = 0.0,
    com: float = 0.0,
    noise: float = 0.0,
    controller: str = "computed_torque",
    gains: Gains | None = None,
    dt: float = DEFAULT_DT,
    conservative: bool = True,
    seed: int = 0,
    progress: Progress | None = None,
) -> xr.Dataset:
    """Tracking over random model errors: the time-optimal motion and, with
    ``conservative``, the eq. (21) profile on the same path under the same plants.

    Run r uses the plant ``perturbed(robot, mass=mass, anchors=anchors, com=com,
    seed=seed + r)``
    and the noise seed ``seed + r`` for both profiles.

    Parameters
    ----------
    robot, trajectory, controller, gains, dt : as for :func:`track`.
    runs : the number of perturbed plants, >= 1.
    mass, anchors, com : the perturbations' sizes (:func:`perturbed`).
    noise : length noise, m.
    conservative : also track :func:`cablecap.motion.conservative_motion`.
    seed : the first seed.
    progress : called as ``progress("runs", done, total)``.

    Returns
    -------
    xarray.Dataset
        Over ``profile`` (``"time_optimal"``, ``"conservative"``) and ``run``:
        ``max_error (profile, run)`` (the largest ``||q - q_ref||`` of the run),
        ``final_error (profile, run)``, ``saturated (profile, run)`` (whether the
        controller ever asked for more than the bounds allow), and per profile
        ``worst_error`` (the largest max_error), ``saturated_fraction`` (of the runs) and
        ``duration`` (s).
    """
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise InputError(f"runs: expected a positive integer, got {runs!r}")
    _check(robot, robot, trajectory, controller)
    perturbed(robot, mass=mass, anchors=anchors, com=com)  # checks the sizes before any run
    refs = {"time_optimal": trajectory}
    if conservative:
        refs["conservative"] = conservative_motion(robot, trajectory)
    shape = (len(refs), runs)
    worst, final, sat = np.empty(shape), np.empty(shape), np.empty(shape, dtype=bool)
    tell(progress, "runs", 0, runs * len(refs))
    for r in range(runs):
        plant = perturbed(robot, mass=mass, anchors=anchors, com=com, seed=seed + r)
        for p, ref in enumerate(refs.values()):
            ds = track(
                robot,
                ref,
                controller=controller,
                plant=plant,
                noise=noise,
                gains=gains,
                dt=dt,
                seed=seed + r,
            )
            worst[p, r], final[p, r] = ds.attrs["max_error"], ds.attrs["final_error"]
            sat[p, r] = bool(ds.saturated.any())
            tell(progress, "runs", r * len(refs) + p + 1, runs * len(refs))
    units = set(robot.units)
    joint = robot.units[0] if len(units) == 1 else "m or rad"
    PR, P = ("profile", "run"), ("profile",)
    return xr.Dataset(
        {
            "max_error": (PR, worst, {"units": joint, "long_name": "largest ||q - q_ref||"}),
            "final_error": (PR, final, {"units": joint, "long_name": "final ||q - q_ref||"}),
            "saturated": (PR, sat, {"units": "1", "long_name": "a force at a bound, short"}),
            "worst_error": (P, worst.max(axis=1), {"units": joint, "long_name": "worst error"}),
            "saturated_fraction": (
                P,
                sat.mean(axis=1),
                {"units": "1", "long_name": "fraction of runs saturated"},
            ),
            "duration": (P, [x.duration for x in refs.values()], {"units": "s"}),
        },
        coords={"profile": list(refs), "run": np.arange(runs)},
        attrs={
            "robot": robot.name,
            "controller": controller,
            "mass_error": float(mass),
            "anchor_error_m": float(anchors),
            "noise_m": float(noise),
            "seed": int(seed),
        },
    )
