"""Braking speeds (:mod:`cablecap.braking`) against an independent reference: the
maximum-deceleration ODE in s integrated by ``scipy.integrate.solve_ivp``, its right side
from an LP over the cable forces (HiGHS), not through the facets of W; the limit curve's
speed from an LP too; bisection on the speed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

import cablecap
from cablecap import InputError, robots
from cablecap.braking import braking_directions, braking_mcs, braking_speed


class _Left(Exception):
    """The reference curve left the feasible set."""


def _terms(robot: cablecap.Robot, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    dyn = cablecap.dynamics(robot, q)
    return dyn.M @ u, dyn.coriolis(u), dyn.G, dyn.L, dyn.f_min, dyn.f_max


def _lp_decel(robot: cablecap.Robot, q: np.ndarray, u: np.ndarray, x: float) -> float | None:
    """min sdd s.t. M u sdd + C x + G = -L^T f, f within bounds; None if infeasible."""
    mu, c, g, L, lo, hi = _terms(robot, q, u)
    a_eq = np.column_stack([mu, L.T])
    res = linprog(
        np.r_[1.0, np.zeros(L.shape[0])],
        A_eq=a_eq,
        b_eq=-(c * x + g),
        bounds=[(None, None), *zip(lo, hi, strict=True)],
        method="highs",
    )
    return float(res.x[0]) if res.status == 0 else None


def _lp_top(robot: cablecap.Robot, q: np.ndarray, u: np.ndarray) -> float:
    """max x s.t. M u sdd + C x + G = -L^T f (the limit curve's x at q), inf if unbounded."""
    mu, c, g, L, lo, hi = _terms(robot, q, u)
    res = linprog(
        np.r_[0.0, -1.0, np.zeros(L.shape[0])],
        A_eq=np.column_stack([mu, c, L.T]),
        b_eq=-g,
        bounds=[(None, None), (0, None), *zip(lo, hi, strict=True)],
        method="highs",
    )
    return np.inf if res.status == 3 else float(res.x[1])


def _held(robot: cablecap.Robot, q: np.ndarray) -> bool:
    _, _, g, L, lo, hi = _terms(robot, q, np.zeros(robot.dof))
    res = linprog(np.zeros(L.shape[0]), A_eq=L.T, b_eq=-g, bounds=list(zip(lo, hi, strict=True)))
    return bool(res.status == 0)


def _reference_passes(
    robot: cablecap.Robot, q: np.ndarray, u: np.ndarray, v: float, reach: float, span: float
) -> bool:
    """The maximum-deceleration curve from (0, v^2) by solve_ivp: feasible all along, stops
    within ``reach`` (and ``span``, the integration's end) at a held pose."""

    def rhs(s: float, y: np.ndarray) -> np.ndarray:
        sdd = _lp_decel(robot, q + s * u, u, max(float(y[0]), 0.0))
        if sdd is None or sdd >= 0:
            raise _Left
        return np.array([2.0 * sdd])

    def stop(s: float, y: np.ndarray) -> float:
        return float(y[0])

    stop.terminal = True  # type: ignore[attr-defined]
    stop.direction = -1  # type: ignore[attr-defined]
    span = min(reach, span)
    try:
        sol = solve_ivp(
            rhs, (0.0, span), [v * v], events=stop, rtol=1e-11, atol=1e-12, max_step=span / 50
        )
    except _Left:
        return False
    if sol.status != 1:
        return False
    s_end = float(sol.t_events[0][0])
    return s_end <= reach and _held(robot, q + s_end * u)


def _reference(
    robot: cablecap.Robot, q: np.ndarray, u: np.ndarray, reach: float, near: float, span: float
) -> float:
    """Reference braking speed: the limit curve's, or bisection in [0.99, 1.01] ``near``
    to 1e-9 (``span``: how far to integrate at most)."""
    top = np.sqrt(_lp_top(robot, q, u))
    if np.isfinite(top) and _reference_passes(robot, q, u, top, reach, span):
        return float(top)
    lo, hi = 0.99 * near, min(1.01 * near, top)
    assert _reference_passes(robot, q, u, lo, reach, span)
    assert not _reference_passes(robot, q, u, hi, reach, span)
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        passes = _reference_passes(robot, q, u, mid, reach, span)
        lo, hi = (mid, hi) if passes else (lo, mid)
    return lo


def test_directions_are_deterministic_unit_rows_with_the_axes() -> None:
    for d, k in ((2, 64), (3, 26), (3, 27), (6, 26), (6, 13)):
        got = braking_directions(d, k)
        assert got.shape == (k, d)
        np.testing.assert_array_equal(got, braking_directions(d, k))
        np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, rtol=0, atol=1e-15)
        for i in range(d):
            for sign in (1.0, -1.0):
                e = np.zeros(d)
                e[i] = sign
                assert np.any(np.all(got == e, axis=1))
        # Distinct rows; on the circle, no gap under half the uniform one.
        gaps = np.linalg.norm(got[:, None] - got[None], axis=-1) + 9 * np.eye(k)
        assert gaps.min() > (np.sin(np.pi / k) if d == 2 else 0.05)
    cube = braking_directions(3, 26)
    assert {int(n) for n in np.round(1 / np.abs(cube).max(axis=1) ** 2)} == {1, 2, 3}
    with pytest.raises(InputError, match="K must be"):
        braking_directions(3, 5)
    with pytest.raises(InputError, match="d must be"):
        braking_directions(0, 5)


def test_input_errors_name_the_culprit() -> None:
    robot = robots.paper_planar()
    with pytest.raises(InputError, match="q: trailing size"):
        braking_speed(robot, np.zeros(3))
    with pytest.raises(InputError, match="q: not finite"):
        braking_speed(robot, [0.1, np.nan])
    with pytest.raises(InputError, match="directions: row 1 is zero"):
        braking_speed(robot, [0.1, 0.2], [[1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(InputError, match="directions: expected shape"):
        braking_speed(robot, [0.1, 0.2], [[1.0, 0.0, 0.0]])
    with pytest.raises(InputError, match="directions: not finite"):
        braking_speed(robot, [0.1, 0.2], [[1.0, np.inf]])
    with pytest.raises(InputError, match="K must be"):
        braking_speed(robot, [0.1, 0.2], 3)
    with pytest.raises(InputError, match="bounds"):
        braking_speed(robot, [0.1, 0.2], bounds=([1.0, 1.0], [0.0, 0.0]))
    with pytest.raises(InputError, match="w_ext"):
        braking_speed(robot, [0.1, 0.2], w_ext=[1.0])
    with pytest.raises(InputError, match="steps"):
        braking_speed(robot, [0.1, 0.2], steps=0)


def test_scaling_the_force_bounds_without_gravity_scales_v_squared_exactly() -> None:
    """With G = 0 and f_min = 0, W(c) = c W(1): (sdd, x) feasible at c = 1 iff (c sdd, c x)
    at c, so the maximum-deceleration curve scales, x_c(s) = c x_1(s): v^2 scales by c and
    the distance stays. With c = 4 every number of the computation scales by a power of 2
    (v by 2, the rows' right sides and tolerances by 4), so it holds bit for bit."""
    base = robots.paper_planar().with_gravity((0.0, 0.0, 0.0))
    strong = base.with_force_bounds(0.0, 4 * 250.0)
    q = np.array([[0.3, 0.2], [1.0, -0.5]])
    one = braking_speed(base, q, 8, steps=8, xtol=1e-4)
    four = braking_speed(strong, q, 8, steps=8, xtol=1e-4)
    assert np.all(one.speed > 0)
    np.testing.assert_array_equal(four.speed, 2 * one.speed)
    np.testing.assert_array_equal(four.distance, one.distance)


def test_a_pose_outside_the_static_workspace_brakes_at_zero() -> None:
    robot = robots.paper_spatial()
    q = np.array([0.3, 0.6, 0.4, 0.1, -0.1, 0.2])
    assert not _held(robot, q)
    got = braking_speed(robot, q, 12)
    np.testing.assert_array_equal(got.speed, np.zeros(12))
    np.testing.assert_array_equal(got.distance, np.zeros(12))
    mcs = braking_mcs(robot, q, 12)
    assert mcs.speed == 0 and mcs.direction.shape == (6,)


def test_the_profile_replays_the_certificate() -> None:
    robot = robots.paper_spatial()
    q = np.array([[0.5, 0.5, 0.5, 0.0, 0.0, 0.0]])
    got = braking_speed(robot, q, 12, profile=True, steps=8, xtol=1e-3)
    prof = got.profile
    assert prof is not None
    assert prof.sd.shape == (1, 12, 9) and prof.forces.shape == (1, 12, 9, 7)
    np.testing.assert_array_equal(prof.sd[..., 0], got.speed)
    assert np.all(prof.sd[..., -1] == 0) and np.all(np.diff(prof.sd, axis=-1) < 0)
    assert np.all(np.diff(prof.s, axis=-1) >= 0) and np.all(np.diff(prof.t, axis=-1) > 0)
    np.testing.assert_array_equal(prof.s[..., -1], got.distance)
    assert np.all(prof.sdd < 0)
    # Forces within the bounds (to W's tolerance) at every node, the robot's own tensions.
    assert prof.feasible.mean() > 0.9
    f = prof.forces[prof.feasible]
    assert np.all(f >= -1e-6) and np.all(f <= 1000 + 1e-6)
    mcs = braking_mcs(robot, q, 12, steps=8, xtol=1e-3)
    assert mcs.speed[0] == got.speed.min()
    np.testing.assert_array_equal(mcs.direction[0], got.directions[np.argmin(got.speed[0])])


def test_the_braking_speed_matches_the_lp_and_solve_ivp_reference() -> None:
    """Within 1e-6 relative: the reference's curve from 1 - 1e-6 times the speed stops
    feasibly, from 1 + 1e-6 times it does not (two reference integrations instead of a
    whole bisection). The spatial robot at the centre of its cube along +x: no facet bounds
    the speed at the start (no Coriolis terms along a translation), so doubling then
    bisection decide (see the module for the planar robot, where the curve grazes the
    limit curve between RK4 stages and 32 steps overestimate by ~0.4%)."""
    robot = robots.paper_spatial()
    q = np.array([0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
    u = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    got = braking_speed(robot, q, u[None], steps=32, xtol=1e-7)
    v, dist = float(got.speed[0]), float(got.distance[0])
    assert got.bisected[0] and 0 < dist < 0.5
    assert np.isinf(_lp_top(robot, q, u))
    assert _reference_passes(robot, q, u, v * (1 - 1e-6), 0.5, 2 * dist)
    assert not _reference_passes(robot, q, u, v * (1 + 1e-6), 0.5, 2 * dist)


def test_a_hybrid_robots_joint_actuators_brake_too() -> None:
    """The joint actuators' columns join the cables' in W: the profile's tau are within
    their bounds, and the carriage's bounds (the caller's) cap the distance."""
    from robots_hybrid import TAU_MAX, TAU_MIN, hybrid

    robot = hybrid()
    q = np.array([[0.0, 0.1, -0.2]])
    box = (np.array([-0.3, -np.inf, -np.inf]), np.array([0.3, np.inf, np.inf]))
    got = braking_speed(robot, q, 6, bounds=box, profile=True, steps=8, xtol=1e-3)
    prof = got.profile
    assert prof is not None and prof.tau.shape == (1, 6, 9, 2)
    assert np.all(got.speed > 0)
    along = np.abs(got.directions[:, 0]) == 1  # +-e_1 (the carriage)
    assert np.all(got.distance[0, along] <= 0.3 + 1e-12)
    ok = prof.feasible
    assert ok.mean() > 0.9
    tau = prof.tau[ok]
    assert np.all(tau >= TAU_MIN - 1e-6) and np.all(tau <= TAU_MAX + 1e-6)
