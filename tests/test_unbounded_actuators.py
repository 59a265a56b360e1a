"""Unbounded joint actuators (tau in (-inf, inf), CASPR's hybrids loaded without tau_max).

The available wrench set is W = Z + span(E_U) (Z the zonotope of the cables and the bounded
actuators, U the unbounded coordinates) and the acceleration set the cylinder
A = M^-1 (Z - G) + V, V = span(M^-1 E_U). The oracles are independent of cablecap's
quotient (``cablecap._acceleration_set``):

- the corners of the bounded part of A projected onto V^perp (an orthonormal basis from
  numpy's QR, checked orthogonal to M^-1 E_U) and scipy's ConvexHull: the SEACM is the
  least facet offset; kappa from Q^T M^-1 N_j in that basis;
- wrench closure by linprog: every +-e_i is a non-negative combination of the generators
  (the cables' -L^T, the bounded actuators' +-e_j where their range holds both signs,
  and +-e_j of the unbounded ones);
- the robot with huge bounds (1e6, 1e8) on the same actuators, whose answers converge to
  the unbounded ones (its extra facets move off to infinity).
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull
from typer.testing import CliRunner

import cablecap
from cablecap import InputError, Link, ModelError, Robot
from cablecap import design as dsn
from cablecap.caspr import initial_pose
from cablecap.cli import app, load_model
from cablecap.modelfile import load, save
from cablecap.multibody import joint_actuation
from robots_hybrid import hybrid

MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"
FASTKIT = MORE / "HCDM" / "FASTKIT_Planar" / "FASTKIT_Planar_bodies.xml"

#: Poses of the built-in hybrid robot (carriage x1, arm q2, tip q3).
POSES = np.array([[0.0, 0.1, -0.2], [0.3, -0.4, 0.5], [-0.2, 0.6, 0.1], [0.1, 1.2, -1.0]])


def bounded(robot: Robot, names: tuple[str, ...], limit: float) -> Robot:
    """``robot`` with the actuators of the links ``names`` on ``[-limit, limit]``
    (``inf``: unbounded)."""
    links = tuple(
        replace(lk, tau_min=(-limit,) * lk.joint_type.dof, tau_max=(limit,) * lk.joint_type.dof)
        if lk.name in names
        else lk
        for lk in robot.links
    )
    return replace(robot, links=links)


#: The carriage unbounded, the arm bounded (k = 1: a 2-D quotient).
FREE_CARRIAGE = bounded(hybrid(), ("carriage",), np.inf)
#: Carriage and arm unbounded (k = 2: a 1-D quotient, an interval).
FREE_BOTH = bounded(hybrid(), ("carriage", "arm"), np.inf)


def quotient_oracle(robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """SEACM, kappa and WCW of ``robot`` at poses ``q (n, d)`` from the dynamics alone."""
    dyn = cablecap.dynamics(robot, q)
    free = list(robot.unbounded_coordinates)
    d = robot.dof
    gens_w = [(-dyn.L[:, i, :]) for i in range(robot.n_cables)]  # (n, d) each
    lo, hi = list(robot.f_min), list(robot.f_max)
    for act in robot.joint_actuators:
        if act.bounded:
            gens_w.append(np.broadcast_to(np.eye(d)[act.coordinate], (len(q), d)))
            lo.append(act.tau_min)
            hi.append(act.tau_max)
    seacm, kappa, wcw = [], [], []
    for k in range(len(q)):
        m_inv = np.linalg.inv(dyn.M[k])
        # V^perp = span(M E_R); kappa's bound depends on the basis, so take cablecap's: the
        # columns M e_j (j in R) orthonormalized in order (numpy's QR, signs aside).
        basis = np.linalg.qr(dyn.M[k][:, [j for j in range(d) if j not in free]])[0]
        np.testing.assert_allclose(basis.T @ m_inv[:, free], 0.0, atol=1e-12)
        gens = basis.T @ m_inv @ np.stack([g[k] for g in gens_w], axis=1)
        centre = basis.T @ (-m_inv @ dyn.G[k])
        corners = centre + np.array(list(itertools.product(*zip(lo, hi, strict=True)))) @ gens.T
        if basis.shape[1] == 1:  # an interval: its inradius about 0
            seacm.append(min(corners.max(), -corners.min()))
        else:
            eq = ConvexHull(corners).equations  # n.x + b <= 0 inside: 0 is -b from facet
            seacm.append(np.min(-eq[:, -1]))
        p = np.einsum("ai,ij,jbc->abc", basis.T, m_inv, dyn.N[k])  # Q^T M^-1 C's matrices
        kappa.append(np.sqrt(sum(np.max(np.abs(np.linalg.eigvalsh(pa))) ** 2 for pa in p)))
        # Positive spanning: each +-e_i a non-negative combination of the generators.
        cols = [g[k] for g in gens_w[: robot.n_cables]]
        for act in robot.joint_actuators:
            e = np.eye(d)[act.coordinate]
            cols += [e] * (act.tau_max > 0) + [-e] * (act.tau_min < 0)
        a = np.stack(cols, axis=1)
        ok = all(
            linprog(np.zeros(a.shape[1]), A_eq=a, b_eq=s * e, bounds=(0, None)).status == 0
            for e in np.eye(d)
            for s in (1.0, -1.0)
        )
        wcw.append(float(ok))
    return {"seacm": np.array(seacm), "kappa": np.array(kappa), "wcw": np.array(wcw)}


def test_model_holds_unbounded_actuators(tmp_path: Path) -> None:
    """(-inf, inf) is an unbounded actuator: validated, saved and loaded as inf, bounded by
    tau_max; a half-line or NaN is refused naming the link."""
    robot = FREE_CARRIAGE
    assert robot.joint_actuators == ((0, -np.inf, np.inf), (1, -4.0, 8.0))
    assert robot.unbounded_coordinates == (0,)
    assert [g.coordinate for g in joint_actuation(robot)] == [1, 1]  # the arm's only
    assert load(save(robot, tmp_path / "free.toml")) == robot
    assert "tau_max = [inf]" in (tmp_path / "free.toml").read_text()
    capped = load(tmp_path / "free.toml", tau_max=[7.0, 8.0])
    assert capped.joint_actuators == ((0, -7.0, 7.0), (1, -8.0, 8.0))
    for lo, hi in ((-1.0, np.inf), (-np.inf, 1.0), (np.inf, np.inf), (-np.inf, -np.inf)):
        with pytest.raises(ModelError, match=r"link 'l': coordinate 0's actuator range"):
            Link("l", "R_Y", tau_min=(lo,), tau_max=(hi,))
    with pytest.raises(ModelError, match="link 'l': tau_max needs 1 numbers"):
        Link("l", "R_Y", tau_min=(-1.0,), tau_max=(np.nan,))


@pytest.mark.skipif(not FASTKIT.is_file(), reason=f"no {FASTKIT}")
def test_caspr_hybrid_loads_unbounded_and_tau_max_bounds_it(tmp_path: Path) -> None:
    """Without --tau-max the actuators are unbounded, and ``cablecap convert`` keeps them;
    with it, bounded."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        free = load_model(str(FASTKIT))
        capped = load_model(str(FASTKIT), tau_max="5")
        result = CliRunner().invoke(app, ["convert", str(FASTKIT), str(tmp_path / "f.toml")])
    assert result.exit_code == 0, result.output
    assert free.unbounded_coordinates == (0, 1, 2, 3)
    assert load(tmp_path / "f.toml") == free
    assert capped.unbounded_coordinates == ()
    assert all(a.tau_max == 5.0 for a in capped.joint_actuators)


@pytest.mark.parametrize("robot", [FREE_CARRIAGE, FREE_BOTH], ids=["k=1", "k=2"])
def test_quotient_metrics_equal_the_projected_corner_hull(robot: Robot) -> None:
    """SEACM (the inradius of the projection onto V^perp), kappa (of Q^T M^-1 C) and WCW
    against the oracles, on a 2-D and a 1-D quotient."""
    got = cablecap.evaluate(robot, POSES, ("seacm", "kappa", "wcw"))
    want = quotient_oracle(robot, POSES)
    np.testing.assert_allclose(got["seacm"], want["seacm"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got["kappa"], want["kappa"], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(got["wcw"], want["wcw"])
    assert np.any(got["seacm"] > 0) and np.any(got["seacm"] < 0)


def test_every_coordinate_free() -> None:
    """Every joint actuated and unbounded: A_a and W are everything (SEACM, ACM, margins
    inf, WCW), kappa 0, and the tensions are the least forces, the actuators taking all."""
    robot = bounded(hybrid(), ("carriage", "arm", "tip"), np.inf)
    got = cablecap.evaluate(robot, POSES, ("seacm", "wcw", "kappa", "sw", "pcw"))
    assert np.all(got["seacm"] == np.inf) and np.all(got["kappa"] == 0.0)
    assert np.all(got["wcw"] == 1.0) and np.all(got["pcw"] == 1.0)
    assert np.all(cablecap.acm(robot, POSES, POSES) == np.inf)
    assert np.all(cablecap.capacity_margin(robot, POSES, cablecap.box([1.0] * 3)) == np.inf)
    t = cablecap.tensions(robot, POSES, POSES, POSES)
    assert t.feasible.all()
    np.testing.assert_array_equal(t.forces, np.broadcast_to(robot.f_min, t.forces.shape))
    made = -np.einsum("nmd,nm->nd", cablecap.dynamics(robot, POSES).L, t.forces) + t.tau
    np.testing.assert_allclose(made, t.wrench, rtol=0, atol=1e-12)


def test_huge_bounds_converge_to_the_unbounded_answers() -> None:
    """SEACM (with and without an external wrench bound), WCW, ACM, capacity margin and
    wrench feasibility of the robot whose carriage has bounds 1e6 and 1e8 equal the
    unbounded robot's (kappa does not depend on the bounds: the unbounded robot's is the
    quotient's, above)."""
    qdot = 0.3 * np.ones_like(POSES)
    desired = cablecap.box([0.2, 0.1, 0.3])
    wrenches = cablecap.box([1.0, 0.5, 0.2])

    def answers(robot: Robot) -> dict[str, np.ndarray]:
        out = cablecap.evaluate(robot, POSES, ("seacm", "wcw", "sw", "pcw"))
        out["seacm_w"] = cablecap.seacm(robot, POSES, w_ext=0.5)
        out["acm"] = cablecap.acm(robot, POSES, qdot, desired)
        out["capacity"] = cablecap.capacity_margin(robot, POSES, wrenches)
        out["wfw"] = cablecap.wrench_feasibility(robot, POSES, wrenches)
        return out

    free = answers(FREE_CARRIAGE)
    assert np.all(np.isfinite(free["acm"])) and np.all(np.isfinite(free["capacity"]))
    for limit in (1e6, 1e8):
        capped = answers(bounded(hybrid(), ("carriage",), limit))
        for name, value in free.items():
            np.testing.assert_allclose(capped[name], value, rtol=1e-7, atol=1e-7, err_msg=name)


@pytest.mark.parametrize("method", ["min_norm", "min_sum"])
def test_tensions_solve_the_other_rows_and_tau_follows(method: str) -> None:
    """Feasible where the huge-bound robot is; forces within bounds; the wrench equation
    holds with tau; the objective is the cables' and the bounded arm's only (linprog /
    the huge-bound robot's least norm over those rows), the carriage taking what its row
    needs."""
    rng = np.random.default_rng(3)
    qdd = rng.normal(scale=2.0, size=POSES.shape)
    qd = rng.normal(scale=0.5, size=POSES.shape)
    got = cablecap.tensions(FREE_CARRIAGE, POSES, qd, qdd, method=method)
    # Not 1e8: the bounded robot's acceptance tolerances scale with its largest bound
    # (BOUND_RTOL, WRENCH_RTOL), and at 1e8 they accept a residual of 0.1 N at pose 2,
    # which the unbounded robot (tolerances from the bounded unknowns) rightly refuses.
    for limit in (1e4, 1e6):
        huge = bounded(hybrid(), ("carriage",), limit)
        want = cablecap.tensions(huge, POSES, qd, qdd, method=method)
        np.testing.assert_array_equal(got.feasible, want.feasible)
    assert got.feasible.any() and not got.feasible.all()
    ok = got.feasible
    dyn = cablecap.dynamics(FREE_CARRIAGE, POSES)
    f, tau = got.forces[ok], got.tau[ok]
    assert np.all(f >= FREE_CARRIAGE.f_min - 1e-9) and np.all(f <= FREE_CARRIAGE.f_max + 1e-9)
    assert np.all(tau[:, 1] >= -4.0 - 1e-9) and np.all(tau[:, 1] <= 8.0 + 1e-9)
    made = -np.einsum("nmd,nm->nd", dyn.L[ok], f)
    made[:, :2] += tau
    np.testing.assert_allclose(made, got.wrench[ok], rtol=0, atol=1e-8)
    for k in np.flatnonzero(ok):
        # rows 1, 2 with the cables and the arm's +-e_1 (its |tau| split for min_sum)
        a = np.hstack([-dyn.L[k].T[1:], np.array([[1.0, -1.0], [0.0, 0.0]])])
        bounds = [*zip(FREE_CARRIAGE.f_min, FREE_CARRIAGE.f_max, strict=True), (0, 8), (0, 4)]
        x = np.concatenate([got.forces[k], [max(got.tau[k, 1], 0), max(-got.tau[k, 1], 0)]])
        if method == "min_sum":
            res = linprog(np.ones(5), A_eq=a, b_eq=got.wrench[k, 1:], bounds=bounds)
            assert res.status == 0
            assert x.sum() == pytest.approx(res.fun, rel=1e-9)
        else:  # no other point of the feasible set has a smaller ||(f, tau_arm)||
            alt = linprog(-x, A_eq=a, b_eq=got.wrench[k, 1:], bounds=bounds)
            assert alt.status == 0
            other = np.sum(alt.x[:3] ** 2) + (alt.x[3] - alt.x[4]) ** 2
            assert np.sum(x[:3] ** 2) + got.tau[k, 1] ** 2 <= other + 1e-9


def test_time_optimal_simulate_and_braking_converge() -> None:
    """time_optimal, simulate and braking_speed (which work in the rows the free actuators
    leave) equal the huge-bound robot's; the braking check's line drive, which has no
    quotient form, refuses naming the robot and the coordinate."""
    path = np.array([[-0.3, 0.25, -0.25], [0.0, 0.35, -0.35], [0.3, 0.25, -0.25]])
    huge = bounded(hybrid(), ("carriage",), 1e8)
    got = cablecap.time_optimal(FREE_CARRIAGE, path, 41, with_forces=False)
    want = cablecap.time_optimal(huge, path, 41, with_forces=False)
    np.testing.assert_allclose(got.sd, want.sd, rtol=1e-7, atol=1e-9)
    assert got.duration == pytest.approx(want.duration, rel=1e-7)
    q0, v0 = POSES[:2], np.zeros((2, 3))

    def desired(t: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.array([40.0, -3.0, 5.0]) * np.cos(3.0 * t)[:, None] - 0.5 * v

    sim = cablecap.simulate(FREE_CARRIAGE, q0, v0, 0.02, 4, desired)
    ref = cablecap.simulate(huge, q0, v0, 0.02, 4, desired)
    np.testing.assert_allclose(sim.q, ref.q, rtol=0, atol=1e-7)
    np.testing.assert_allclose(sim.residual, ref.residual, rtol=0, atol=1e-6)
    dirs = cablecap.braking_directions(3, 8)
    brake = cablecap.braking_speed(FREE_CARRIAGE, POSES[:2], dirs)
    # 1e4, not more: the bounded robot's feasibility tolerance grows with its bounds
    capped = cablecap.braking_speed(bounded(hybrid(), ("carriage",), 1e4), POSES[:2], dirs)
    np.testing.assert_allclose(brake.speed, capped.speed, rtol=1e-6)
    assert np.all(np.isfinite(brake.speed)) and np.any(brake.speed > 0)
    with pytest.raises(InputError, match=r"check_braking: 'hybrid planar' .* on x1 \(no tau"):
        cablecap.check_braking(FREE_CARRIAGE, POSES[0], dirs[:1], speed=0.1)


@pytest.mark.skipif(not FASTKIT.is_file(), reason=f"no {FASTKIT}")
def test_caspr_hybrid_quotient_and_huge_bounds() -> None:
    """FASTKIT_Planar (d = 7, four unbounded coordinates: a 3-D quotient of 4 cables): the
    SEACM, kappa and WCW equal the oracle; the SEACM and WCW equal those with bounds 1e8."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        free = load(FASTKIT)
        huge = load(FASTKIT, tau_max=1e8)
    q = initial_pose(FASTKIT) + 0.05 * np.random.default_rng(0).normal(size=(4, 7))
    got = cablecap.evaluate(free, q, ("seacm", "kappa", "wcw"))
    want = quotient_oracle(free, q)
    np.testing.assert_allclose(got["seacm"], want["seacm"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got["kappa"], want["kappa"], rtol=1e-9)
    np.testing.assert_array_equal(got["wcw"], want["wcw"])
    capped = cablecap.evaluate(huge, q, ("seacm", "wcw"))
    np.testing.assert_allclose(capped["seacm"], got["seacm"], rtol=1e-7, atol=1e-7)
    np.testing.assert_array_equal(capped["wcw"], got["wcw"])


@pytest.mark.parametrize("robot", [FREE_CARRIAGE, hybrid()], ids=["unbounded", "bounded"])
def test_design_metrics_equal_the_metrics(robot: Robot) -> None:
    """The design's differentiable metrics (:func:`cablecap.design.metric`, at the robot's
    own numbers) on a hybrid robot: SEACM, kappa and the capacity margin equal the
    metrics' (the capacity margin with the joint actuators, in the rows the unbounded ones
    leave)."""
    wrenches = cablecap.box([1.0, 0.5, 0.2])
    d = dsn.design(robot, {"force-max": 10.0})
    got = {
        name: np.asarray(dsn.metric(d, d.x0, POSES, name=name, desired_wrenches=w))
        for name, w in (("seacm", None), ("kappa", None), ("capacity_margin", wrenches))
    }
    want = cablecap.evaluate(robot, POSES, ("seacm", "kappa"))
    np.testing.assert_allclose(got["seacm"], want["seacm"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got["kappa"], want["kappa"], rtol=1e-9)
    margin = cablecap.capacity_margin(robot, POSES, wrenches)
    np.testing.assert_allclose(got["capacity_margin"], margin, rtol=1e-9, atol=1e-9)
