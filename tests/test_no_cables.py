"""A robot moved by its joint actuators alone (a CASPR cable set without cables, such as
PlanarSnakeArm's ``Empty``): it loads and computes, as CASPR does. The carriage-and-arm
of ``robots_hybrid`` without its cables is the example: with bounded actuators its
acceleration set is M^-1 (box of tau - G), whose inradius is checked against the corners'
ConvexHull; with unbounded ones every coordinate is free."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

import cablecap
from cablecap import InputError
from cablecap.modelfile import load, save
from robots_hybrid import hybrid


def _arm(bounded: bool) -> cablecap.Robot:
    """The hybrid robot's carriage and arm (its tip link and cables left out)."""
    robot = hybrid()
    links = robot.links[:2]
    if not bounded:
        links = tuple(replace(lk, tau_min=(-np.inf,), tau_max=(np.inf,)) for lk in links)
    return replace(
        robot, name="actuators only", links=links, cables=(), coordinates=(), periodic=()
    )


Q = np.array([[0.1, 0.3], [-0.2, 1.1], [0.0, -0.7]])


def test_bounded_actuators_alone_give_the_corner_hull_inradius() -> None:
    robot = _arm(bounded=True)
    got = cablecap.seacm(robot, Q)
    for q, value in zip(Q, got, strict=True):
        dyn = cablecap.dynamics(robot, q)
        lo = [lk.tau_min[0] for lk in robot.links]
        hi = [lk.tau_max[0] for lk in robot.links]
        corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
        accel = np.linalg.solve(dyn.M, (corners - dyn.G).T).T
        hull = ConvexHull(accel)
        # Facets a.x + b <= 0 inside (unit a): the origin's distance to each is -b.
        assert value == pytest.approx(np.min(-hull.equations[:, -1]), rel=1e-9)
    assert np.all(cablecap.wrench_closure(robot, Q))


def test_unbounded_actuators_alone_leave_every_coordinate_free() -> None:
    robot = _arm(bounded=False)
    assert np.all(np.isinf(cablecap.seacm(robot, Q)))
    assert np.all(cablecap.wrench_closure(robot, Q))
    assert np.all(cablecap.static_equilibrium(robot, Q))
    assert np.all(cablecap.kappa(robot, Q) == 0)
    qd, qdd = np.full_like(Q, 0.4), np.full_like(Q, -1.5)
    got = cablecap.tensions(robot, Q, qd, qdd)
    assert got.forces.shape == (3, 0) and np.all(got.feasible)
    # tau is the inverse dynamics, M qdd + C + G.
    dyn = cablecap.dynamics(robot, Q)
    need = np.einsum("nij,nj->ni", dyn.M, qdd) + dyn.coriolis(qd) + dyn.G
    np.testing.assert_allclose(got.tau, need, rtol=1e-12, atol=1e-12)
    assert np.all(np.isinf(cablecap.braking_speed(robot, Q[0], 4).speed))
    with pytest.raises(InputError, match="nothing bounds the motion"):
        cablecap.time_optimal(robot, Q[:2], 11)


def test_a_robot_without_cables_round_trips(tmp_path: Path) -> None:
    for bounded in (True, False):
        robot = _arm(bounded)
        path = save(robot, tmp_path / f"arm{bounded}.toml")
        assert load(path) == robot
