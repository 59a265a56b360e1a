"""Hybrid robots in motion: tensions, time_optimal and simulate with the joint actuators.

The robot is the hand-built hybrid planar one (``robots_hybrid.py``): three cables and
actuators on two of its three coordinates, -L^T f + S tau = w. Everything is checked
against what the test computes itself: scipy's linprog (HiGHS) for feasibility, the LP's
optimum and the speed limit, DAQP for the QP, a hand-written Runge-Kutta step for the
simulation. The same robot with its actuators removed (``passive``) shows what they add.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import daqp
import numpy as np
import pytest
import xarray as xr
from scipy.optimize import linprog
from typer.testing import CliRunner

import cablecap
from cablecap import InputError
from cablecap.cli import app
from cablecap.modelfile import save
from robots_hybrid import TAU_MAX, TAU_MIN, hybrid, passive

tensions_numpy = importlib.import_module("cablecap.tension_distribution._numpy")

ROBOT = hybrid()
CABLES = passive(ROBOT)  # the same robot, cables alone
S = np.eye(3)[:, [0, 1]]  # the actuated coordinates: the carriage x and the arm's angle
N = 300
#: Waypoints along which the cables alone can move the robot (slowly), for comparison.
PATH = np.array([[-0.3, 0.25, -0.25], [0.0, 0.35, -0.35], [0.3, 0.25, -0.25]])
MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"
runner = CliRunner()


def draw(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random motions driven by (f, tau) drawn about the middle of their bounds, scaled
    by U(0, 3) per pose (so some lie outside the bounds and many motions are not
    feasible): the accelerations they give by eq. (1)."""
    rng = np.random.default_rng(seed)
    q = np.column_stack(
        [rng.uniform(-0.5, 0.5, n), rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n)]
    )
    qdot = rng.normal(0.0, 0.5, (n, 3))
    dyn = cablecap.dynamics(ROBOT, q)
    lo = np.concatenate([dyn.f_min, np.broadcast_to(TAU_MIN, (n, 2))], axis=1)
    hi = np.concatenate([dyn.f_max, np.broadcast_to(TAU_MAX, (n, 2))], axis=1)
    x = 0.5 * (lo + hi) + rng.uniform(0, 3.0, (n, 1)) * rng.uniform(-1, 1, (n, 5)) * 0.5 * (hi - lo)
    w = np.einsum("ndm,nm->nd", -np.swapaxes(dyn.L, 1, 2), x[:, :3]) + x[:, 3:] @ S.T
    qddot = np.linalg.solve(dyn.M, (w - dyn.coriolis(qdot) - dyn.G)[..., None])[..., 0]
    return q, qdot, qddot


def system(robot: cablecap.Robot, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray):
    """Per pose: A = [-L^T, S] (the actuators' columns only if the robot has them), the
    wrench w = M qdd + C + G and the bounds of (f, tau)."""
    dyn = cablecap.dynamics(robot, q)
    w = np.einsum("nij,nj->ni", dyn.M, qddot) + dyn.coriolis(qdot) + dyn.G
    n, k = q.shape[0], len(robot.joint_actuators)
    a = np.concatenate([-np.swapaxes(dyn.L, 1, 2), np.broadcast_to(S[:, :k], (n, 3, k))], 2)
    lo = np.concatenate([dyn.f_min, np.broadcast_to(TAU_MIN[:k], (n, k))], axis=1)
    hi = np.concatenate([dyn.f_max, np.broadcast_to(TAU_MAX[:k], (n, k))], axis=1)
    return a, w, lo, hi


def lp_feasible(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    res = linprog(np.zeros(a.shape[1]), A_eq=a, b_eq=w, bounds=np.column_stack([lo, hi]))
    assert res.status in (0, 2), res.message
    return bool(res.status == 0)


def lp_min_effort(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """min sum f + sum |tau| by linprog, |tau| through slack variables s >= +-tau."""
    m, k = 3, a.shape[1] - 3
    cost = np.concatenate([np.ones(m), np.zeros(k), np.ones(k)])
    a_eq = np.hstack([a, np.zeros((3, k))])
    a_ub = np.vstack(
        [
            np.hstack([np.zeros((k, m)), np.eye(k), -np.eye(k)]),
            np.hstack([np.zeros((k, m)), -np.eye(k), -np.eye(k)]),
        ]
    )
    bounds = [*zip(lo, hi, strict=True), *[(0.0, None)] * k]
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(2 * k), A_eq=a_eq, b_eq=w, bounds=bounds)
    assert res.status == 0, res.message
    return float(res.fun)


def daqp_min_norm(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d, m = a.shape
    sense = np.concatenate([np.zeros(m, np.int32), np.full(d, 5, np.int32)])
    x, _, flag, _ = daqp.solve(
        np.eye(m), np.zeros(m), a.copy(), np.concatenate([hi, w]), np.concatenate([lo, w]), sense
    )
    assert flag == 1, f"DAQP exit flag {flag}"
    return np.asarray(x)


@pytest.fixture(scope="module")
def motions():
    q, qdot, qddot = draw(N, seed=3)
    got = {m: cablecap.tensions(ROBOT, q, qdot, qddot, method=m) for m in ("min_norm", "min_sum")}
    return (q, qdot, qddot), system(ROBOT, q, qdot, qddot), got


def test_tensions_solve_the_hybrid_equation_within_bounds(motions) -> None:
    """Where feasible: -L^T f + S tau = w to 1e-9 of the wrench's scale, f and tau in
    bounds; feasible exactly where linprog finds (f, tau), NaN elsewhere."""
    _, (a, w, lo, hi), got = motions
    want = np.array([lp_feasible(a[k], w[k], lo[k], hi[k]) for k in range(N)])
    assert 0.2 < want.mean() < 0.9  # both kinds drawn
    for r in got.values():
        assert r.forces.shape == (N, 3) and r.tau.shape == (N, 2)
        np.testing.assert_array_equal(r.feasible, want)
        x = np.concatenate([r.forces, r.tau], axis=1)[want]
        assert np.all(x >= lo[want]) and np.all(x <= hi[want])
        miss = np.linalg.norm(np.einsum("ndm,nm->nd", a[want], x) - w[want], axis=1)
        assert np.all(miss <= 1e-9 * (np.linalg.norm(w[want], axis=1) + 60.0))
        np.testing.assert_allclose(r.residual[want], miss, rtol=0, atol=1e-12)
        assert np.isnan(r.forces[~want]).all() and np.isnan(r.tau[~want]).all()


def test_tensions_optima_equal_independent_solvers(motions) -> None:
    """min_norm: DAQP's least ||(f, tau)||; min_sum: linprog's least sum f + sum |tau|."""
    _, (a, w, lo, hi), got = motions
    ok = np.flatnonzero(got["min_norm"].feasible)
    for k in ok:
        x = daqp_min_norm(a[k], w[k], lo[k], hi[k])
        ours = np.concatenate([got["min_norm"].forces[k], got["min_norm"].tau[k]])
        np.testing.assert_allclose(ours, x, rtol=0, atol=1e-7 * 60.0)
        best = lp_min_effort(a[k], w[k], lo[k], hi[k])
        effort = got["min_sum"].forces[k].sum() + np.abs(got["min_sum"].tau[k]).sum()
        assert effort == pytest.approx(best, rel=1e-8, abs=1e-9)


def test_past_the_enumeration_limit_highs_includes_the_actuators(
    motions, monkeypatch: pytest.MonkeyPatch
) -> None:
    (q, qdot, qddot), _, got = motions
    monkeypatch.setattr(tensions_numpy, "MAX_CANDIDATES", 4)
    k = slice(0, 30)
    for method in ("min_norm", "min_sum"):
        r = cablecap.tensions(ROBOT, q[k], qdot[k], qddot[k], method=method)
        np.testing.assert_array_equal(r.feasible, got[method].feasible[k])
        ok = r.feasible
        if method == "min_norm":
            np.testing.assert_allclose(r.tau[ok], got[method].tau[k][ok], atol=1e-6)
        effort = r.forces[ok].sum(-1) + np.abs(r.tau[ok]).sum(-1)
        ref = got[method].forces[k][ok].sum(-1) + np.abs(got[method].tau[k][ok]).sum(-1)
        np.testing.assert_allclose(effort, ref, rtol=1e-7)


def test_a_wrench_only_the_actuators_reach_is_reached() -> None:
    """At rest at q = (0, 0.1, -0.2) the cables alone cannot hold the robot (linprog on
    -L^T f = G), the cables with the actuators can: tensions finds (f, tau)."""
    q = np.array([[0.0, 0.1, -0.2]])
    z = np.zeros_like(q)
    a, w, lo, hi = system(CABLES, q, z, z)
    assert not lp_feasible(a[0], w[0], lo[0], hi[0])
    assert not cablecap.tensions(CABLES, q, z, z).feasible[0]
    a, w, lo, hi = system(ROBOT, q, z, z)
    assert lp_feasible(a[0], w[0], lo[0], hi[0])
    for method in ("min_norm", "min_sum"):
        r = cablecap.tensions(ROBOT, q, z, z, method=method)
        assert r.feasible[0]
        x = np.concatenate([r.forces[0], r.tau[0]])
        assert np.linalg.norm(a[0] @ x - w[0]) < 1e-9 * (np.linalg.norm(w[0]) + 60.0)
        assert np.any(np.abs(r.tau[0]) > 1e-3)


def test_closed_forms_and_forces_for_refuse_hybrid_robots() -> None:
    q = np.zeros((1, 3))
    for method in ("closed_form", "improved_closed_form"):
        with pytest.raises(InputError, match=rf"{method}.*carriage \(x1\), arm \(q2\).*min_norm"):
            cablecap.tensions(ROBOT, q, q, q, method=method)
        assert cablecap.tensions(CABLES, q, q, q, method=method).tau.shape == (1, 0)
    from cablecap.tension_distribution import actuation_for, forces_for

    with pytest.raises(
        InputError, match=r"forces_for: .*carriage \(x1\), arm \(q2\).*actuation_for"
    ):
        forces_for(ROBOT, q, q, q)
    f, tau, residual = actuation_for(ROBOT, q, q, q)
    assert f.shape == (1, 3) and tau.shape == (1, 2) and residual.shape == (1,)


def test_time_optimal_uses_the_actuators() -> None:
    """Faster than the cables alone on the same path; (f, tau) in bounds realising the
    motion; the speed limit at some grid points equals linprog's largest sd^2 for which
    some sdd and (f, tau) in bounds give the wrench M (q' sdd + q'' sd^2) + C sd^2 + G."""
    n = 61
    got = cablecap.time_optimal(ROBOT, PATH, n)
    alone = cablecap.time_optimal(CABLES, PATH, n, with_forces=False)
    assert got.duration < 0.9 * alone.duration
    assert got.tau.shape == (n, 2) and alone.tau.shape == (n, 0)
    a, w, lo, hi = system(ROBOT, got.q, got.qdot, got.qddot)
    x = np.concatenate([got.forces, got.tau], axis=1)
    assert np.all(x >= lo - 1e-9 * 60) and np.all(x <= hi + 1e-9 * 60)
    np.testing.assert_allclose(np.einsum("ndm,nm->nd", a, x), w, rtol=0, atol=1e-7 * 60)
    assert np.any(np.abs(got.tau) > 1.0)
    # with an external wrench, (f, tau) balance it too (eq. 1)
    ext = np.array([2.0, 0.5, -0.3])
    pushed = cablecap.time_optimal(ROBOT, PATH, n, w_ext=ext)
    a2, w2, _, _ = system(ROBOT, pushed.q, pushed.qdot, pushed.qddot)
    made = np.einsum("ndm,nm->nd", a2, np.concatenate([pushed.forces, pushed.tau], axis=1))
    np.testing.assert_allclose(made, w2 + ext, rtol=0, atol=1e-7 * 60)
    dyn = cablecap.dynamics(ROBOT, got.q)
    assert np.all(np.isfinite(got.sd_max))  # the path bends: every point has a limit
    for k in (0, n // 3, n // 2, n - 1):
        ma = dyn.M[k] @ got.dq[k]
        mb = dyn.M[k] @ got.ddq[k] + np.einsum("j,ijk,k->i", got.dq[k], dyn.N[k], got.dq[k])
        # unknowns (u, x, f, tau): ma u + mb x - A (f, tau) = -G, maximise x >= 0
        a_eq = np.hstack([ma[:, None], mb[:, None], -a[k]])
        bounds = [(None, None), (0.0, None), *zip(lo[k], hi[k], strict=True)]
        res = linprog(np.r_[0.0, -1.0, np.zeros(5)], A_eq=a_eq, b_eq=-dyn.G[k], bounds=bounds)
        assert res.status == 0, res.message
        assert got.sd_max[k] == pytest.approx(np.sqrt(res.x[1]), rel=1e-6)


def test_simulate_follows_with_the_actuators_and_not_without() -> None:
    """A desired acceleration the hybrid robot can produce is followed exactly: the same
    states as a hand-written classic Runge-Kutta integration of qdd = desired, to 1e-9;
    the recorded (f, tau) are in bounds and produce M qdd + C + G. The cables alone
    cannot produce it (residual > 0)."""
    q0 = np.array([[0.0, 0.1, -0.2]])
    v0 = np.zeros((1, 3))
    a0 = np.array([0.4, -0.3, 0.5])

    def desired(t: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return a0 * np.cos(3.0 * t)[:, None] - 0.5 * v

    h, steps = 0.02, 5
    traj = cablecap.simulate(ROBOT, q0, v0, h, steps, desired)
    q, v, t = q0.copy(), v0.copy(), np.zeros(1)
    for i in range(steps):
        k1q, k1v = v, desired(t, q, v)
        k2q = v + 0.5 * h * k1v
        k2v = desired(t + 0.5 * h, q + 0.5 * h * k1q, k2q)
        k3q = v + 0.5 * h * k2v
        k3v = desired(t + 0.5 * h, q + 0.5 * h * k2q, k3q)
        k4q = v + h * k3v
        k4v = desired(t + h, q + h * k3q, k4q)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        t = t + h
        np.testing.assert_allclose(traj.q[i + 1], q, rtol=0, atol=1e-9)
        np.testing.assert_allclose(traj.qdot[i + 1], v, rtol=0, atol=1e-9)
    assert traj.tau.shape == (steps, 1, 2) and np.all(traj.residual < 1e-9)
    # the recorded actuation at each step start realises the desired acceleration
    qs, vs = traj.q[:-1, 0], traj.qdot[:-1, 0]
    a, w, lo, hi = system(ROBOT, qs, vs, desired(traj.t[:-1, 0], qs, vs))
    x = np.concatenate([traj.f[:, 0], traj.tau[:, 0]], axis=1)
    assert np.all(x >= lo) and np.all(x <= hi)
    np.testing.assert_allclose(np.einsum("ndm,nm->nd", a, x), w, rtol=0, atol=1e-7)
    alone = cablecap.simulate(CABLES, q0, v0, h, 1, desired)
    assert alone.residual[0, 0] > 0.1 and alone.tau.shape == (1, 1, 0)


def invoke(*args: str):
    return runner.invoke(app, ["--no-cache", *args])


def one_error_line(result, *culprits: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cablecap: error: "), result.stderr
    for c in culprits:
        assert c in lines[0], lines[0]


def test_cli_trajectory_on_a_hybrid_model(tmp_path: Path) -> None:
    """--tau-max overrides the model's bounds (+-30 on the carriage, +-8 on the arm); the
    Dataset has tau (s, actuator) within them, realising the motion with the forces."""
    model = save(ROBOT, tmp_path / "hybrid.toml")
    out = tmp_path / "t.nc"
    waypoints = ";".join(",".join(f"{v:g}" for v in p) for p in PATH)
    args = ("trajectory", str(model), "--out", str(out), "--waypoints", waypoints, "--n", "41")
    result = invoke(*args, "--tau-max", "30,8")
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as ds:
        assert ds.tau.dims == ("s", "actuator") and list(ds.actuator.values) == ["x1", "q2"]
        np.testing.assert_array_equal(ds.tau_max.values, [30.0, 8.0])
        np.testing.assert_array_equal(ds.tau_min.values, [-30.0, -8.0])
        tau, f = ds.tau.values, ds.forces.values
        assert np.all(np.abs(tau) <= [30.0, 8.0])
        dyn = cablecap.dynamics(ROBOT, ds.q.values)
        w = np.einsum("nij,nj->ni", dyn.M, ds.qddot.values) + dyn.coriolis(ds.qdot.values) + dyn.G
        made = -np.einsum("nmd,nm->nd", dyn.L, f) + tau @ S.T
        np.testing.assert_allclose(made, w, rtol=0, atol=1e-7 * 60)
    one_error_line(invoke(*args, "--method", "closed_form"), "closed_form", "carriage", "min_norm")
