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
    with pytest.raises(InputError, match="n: expected an integer"):
        braking_speed(robot, [0.1, 0.2], n=0)


def test_scaling_the_force_bounds_without_gravity_scales_v_squared_exactly() -> None:
    """With G = 0 and f_min = 0, W(c) = c W(1): (sdd, x) feasible at c = 1 iff (c sdd, c x)
    at c, so the maximum-deceleration curve scales, x_c(s) = c x_1(s): v^2 scales by c and
    the distance stays. With c = 4 every number of the computation scales by a power of 2
    (v by 2, the rows' right sides and tolerances by 4; the horizon, a speed squared over a
    deceleration, not at all), so it holds bit for bit."""
    base = robots.paper_planar().with_gravity((0.0, 0.0, 0.0))
    strong = base.with_force_bounds(0.0, 4 * 250.0)
    q = np.array([[0.3, 0.2], [1.0, -0.5]])
    one = braking_speed(base, q, 8, n=8)
    four = braking_speed(strong, q, 8, n=8)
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


def _slack(robot: cablecap.Robot, q: np.ndarray, u: np.ndarray, sdd: float, x: float) -> float:
    """The largest margin t with f_min + t <= f <= f_max - t producing the wrench of
    (sdd, x = sd^2) along u at q (an LP over the forces, not the facets): >= 0 where the
    forces exist."""
    mu, c, g, L, lo, hi = _terms(robot, q, u)
    m = L.shape[0]
    res = linprog(
        np.r_[np.zeros(m), -1.0],
        A_ub=np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]]),
        b_ub=np.r_[-lo, hi],
        A_eq=np.column_stack([-L.T, np.zeros(mu.size)]),
        b_eq=mu * sdd + c * x + g,
        bounds=[(None, None)] * (m + 1),
        method="highs",
    )
    return float(res.x[-1]) if res.status == 0 else -np.inf


def test_the_profile_replays_the_certificate() -> None:
    """The profile comes to rest at the distance it reports, its forces within their
    bounds at every node; replayed between the nodes (sdd constant on a step, so sd^2
    linear in s) the wrench stays feasible to second order in the step: an LP over the
    forces at 4 points inside every step finds them within bounds up to a few newtons
    (the bounds are 0..1000 N)."""
    robot = robots.paper_spatial()
    q = np.array([[0.5, 0.5, 0.5, 0.0, 0.0, 0.0]])
    got = braking_speed(robot, q, 12, profile=True, n=8)
    prof = got.profile
    assert prof is not None
    assert prof.sd.shape == (1, 12, 9) and prof.forces.shape == (1, 12, 9, 7)
    np.testing.assert_array_equal(prof.sd[..., 0], got.speed)
    assert np.all(got.speed > 0) and np.all(prof.sd[..., -1] == 0)
    assert np.all(np.diff(prof.s, axis=-1) >= 0) and np.all(np.diff(prof.t, axis=-1) >= 0)
    np.testing.assert_array_equal(prof.s[..., -1], got.distance)
    assert prof.feasible.all()
    assert np.all(prof.forces >= -1e-6) and np.all(prof.forces <= 1000 + 1e-6)
    worst = np.inf
    for k in (0, 5, 11):
        u = got.directions[k]
        s, sd, sdd = prof.s[0, k], prof.sd[0, k], prof.sdd[0, k]
        for i in np.flatnonzero(np.diff(s) > 0):
            for frac in (0.2, 0.4, 0.6, 0.8):
                at = s[i] + frac * (s[i + 1] - s[i])
                x = sd[i] ** 2 + 2 * sdd[i] * (at - s[i])
                worst = min(worst, _slack(robot, q[0] + at * u, u, sdd[i], x))
    assert worst > -5.0, worst
    mcs = braking_mcs(robot, q, 12, n=8)
    assert mcs.speed[0] == got.speed.min()
    np.testing.assert_array_equal(mcs.direction[0], got.directions[np.argmin(got.speed[0])])


def test_the_braking_speed_converges_to_the_lp_and_solve_ivp_reference() -> None:
    """The spatial robot at the centre of its cube along +x and the planar robot at
    q = (1, -0.5) rad along +q1: the speed rises towards the reference's as the step
    shrinks (first order), and at n = 512 the reference's curve stops feasibly from
    0.99 times it and not from 1.01 times it (two integrations, not a bisection; measured:
    the reference's is 0.04 % above on the planar robot, 0.2 % on the spatial one, whose
    horizon is the way to the bound, 0.5 m)."""
    cases = (
        (robots.paper_spatial(), [0.5, 0.5, 0.5, 0.0, 0.0, 0.0], 0.5),
        (robots.paper_planar(), [1.0, -0.5], np.inf),
    )
    for robot, pose, reach in cases:
        q = np.asarray(pose, dtype=float)
        u = np.eye(robot.dof)[0]
        got = {n: braking_speed(robot, q, u[None], n=n) for n in (32, 128, 512)}
        speeds = [float(got[n].speed[0]) for n in (32, 128, 512)]
        assert speeds[0] < speeds[1] < speeds[2], speeds
        far = min(reach, 4 * float(got[512].distance[0]))
        assert _reference_passes(robot, q, u, speeds[2] * (1 - 1e-2), reach, far)
        assert not _reference_passes(robot, q, u, speeds[2] * (1 + 1e-2), reach, far)


def test_a_hybrid_robots_joint_actuators_brake_too() -> None:
    """The joint actuators' columns join the cables' in W: the profile's tau are within
    their bounds, and the carriage's bounds (the caller's) cap the distance."""
    from robots_hybrid import TAU_MAX, TAU_MIN, hybrid

    robot = hybrid()
    q = np.array([[0.0, 0.1, -0.2]])
    box = (np.array([-0.3, -np.inf, -np.inf]), np.array([0.3, np.inf, np.inf]))
    got = braking_speed(robot, q, 6, bounds=box, profile=True, n=8)
    prof = got.profile
    assert prof is not None and prof.tau.shape == (1, 6, 9, 2)
    assert np.all(got.speed > 0)
    along = np.abs(got.directions[:, 0]) == 1  # +-e_1 (the carriage)
    assert np.all(got.distance[0, along] <= 0.3 + 1e-12)
    ok = prof.feasible
    assert ok.all()
    tau = prof.tau[ok]
    assert np.all(tau >= TAU_MIN - 1e-6) and np.all(tau <= TAU_MAX + 1e-6)


@pytest.mark.timeout(300)  # the pool must not hang: fail here, not at the suite's limit
def test_chunks_on_threads_give_the_serial_results_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Lines beyond one chunk run on worker threads from the main thread, in order; from any
    other thread (a caller's own, e.g. dask's) they run one chunk after the other. Each
    chunk is computed the same way either way, so the results are equal bit for bit."""
    import threading

    import cablecap.braking

    # Chunks of 16 lines at n = 8 (so a few poses make several, at small compiled sizes).
    monkeypatch.setattr(cablecap.braking, "_POINTS_PER_CHUNK", 16 * 9)
    robot = robots.paper_planar()
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (6, 2))
    threaded = braking_speed(robot, q, 8, n=8)  # 48 lines: three chunks
    got: dict[str, object] = {}
    worker = threading.Thread(target=lambda: got.update(serial=braking_speed(robot, q, 8, n=8)))
    worker.start()
    worker.join(timeout=240)
    assert not worker.is_alive(), "braking_speed from a second thread did not finish"
    serial = got["serial"]
    assert isinstance(serial, cablecap.BrakingSpeed)
    assert np.any(threaded.speed > 0)
    np.testing.assert_array_equal(threaded.speed, serial.speed)
    np.testing.assert_array_equal(threaded.distance, serial.distance)


def test_the_horizon_grows_past_a_late_stop_and_shrinks_to_an_early_one() -> None:
    """Two lines of the simulation check's random sample (measured at n = 64). Planar: a
    stop 2 rad on allowed 14.5 rad/s before, when the horizon grew only where the stop
    needed all of it; a faster braking rests 5.9 rad on (25.4 rad/s), and its profile
    replays. Spatial: the stop is 7 mm and the horizon's steps were too long for it (1.0
    m/s at n = 64, 1.6 at n = 4,096 before); a horizon refined to the stop gets 1.64."""
    planar = robots.paper_planar()
    q, u = np.array([-3.05432619, -1.98967535]), np.array([0.76454803, -0.64456676])
    got = braking_speed(planar, q, u[None], profile=True, n=64)
    prof = got.profile
    assert prof is not None and prof.feasible.all()
    assert got.speed[0] > 25 and got.distance[0] > np.pi
    s, sd, sdd = prof.s[0], prof.sd[0], prof.sdd[0]
    step = np.flatnonzero(np.diff(s) > 0)
    # The planar robot's bounds are 0..250 N: a few newtons between the nodes.
    worst = min(
        _slack(
            planar,
            q + (s[i] + 0.5 * (s[i + 1] - s[i])) * u,
            u,
            sdd[i],
            sd[i] ** 2 + sdd[i] * (s[i + 1] - s[i]),
        )
        for i in step[::4]
    )
    assert worst > -5.0, worst
    spatial = robots.paper_spatial()
    q = np.array([0.46, 0.86, 0.06, 0.0, 0.0, 0.0])
    u = np.array([0.22858342, -0.18175189, -0.05530795, -0.42171211, -0.24633121, 0.8204491])
    speed = braking_speed(spatial, q, u[None], n=64).speed[0]
    assert speed > 1.62, speed
