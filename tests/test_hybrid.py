"""Hybrid robots: joint actuators beside the cables, W = {-L^T f + S tau : bounds}.

The oracle is the 2^(m+k) corners + ConvexHull construction (``oracles.py``) with the
joint actuators as k extra generators: M^-1 e_j on [tau_min, tau_max] in the acceleration
set, e_j in the wrench set. The robot (``robots_hybrid.py``) is planar: an actuated carriage
(P_X) carrying an actuated arm (R_Y) carrying an unactuated link (R_Y) that three cables
pull. WCW for a hybrid robot (the definition taken): the cables' -L_i^T, which only pull,
and the actuators' +-e_j (the ones whose range holds both signs) positively span R^d.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import cablecap
from cablecap import InputError, Link, LoadError, ModelError
from cablecap.cli import load_model
from cablecap.modelfile import load, save
from oracles import hull_signed_distance
from robots_hybrid import TAU_MAX, TAU_MIN, hybrid

MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"


def test_hybrid_metrics_equal_the_corner_hull_with_actuator_generators() -> None:
    robot = hybrid()
    assert robot.joint_actuators == ((0, -30.0, 30.0), (1, -4.0, 8.0))
    q = np.array([[0.0, 0.1, -0.2], [0.3, -0.4, 0.5], [-0.2, 0.6, 0.1]])
    got = cablecap.evaluate(robot, q, ("seacm", "wcw", "kappa"))
    dyn = cablecap.dynamics(robot, q)
    d = robot.dof
    lo = np.concatenate([robot.f_min, TAU_MIN])
    hi = np.concatenate([robot.f_max, TAU_MAX])
    units = np.eye(d)[:, [0, 1]]  # S: the actuated coordinates
    for k in range(len(q)):
        m_inv = np.linalg.inv(dyn.M[k])
        gens = m_inv @ np.hstack([-dyn.L[k].T, units])  # A_a(q, 0), eq. (7), hybrid
        centre = -m_inv @ dyn.G[k]
        want = hull_signed_distance(gens, lo, hi, centre, np.zeros((1, d)))[0]
        size = float(np.linalg.norm(gens, axis=0) @ np.maximum(np.abs(lo), np.abs(hi)))
        assert got["seacm"][k] == pytest.approx(want, rel=0, abs=1e-9 * size)
        # WCW: cables pull (t in [0, 1]), the actuators push both ways (t in [-1, 1]).
        cone = hull_signed_distance(
            np.hstack([-dyn.L[k].T, units]),
            np.array([0.0, 0.0, 0.0, -1.0, -1.0]),
            np.ones(5),
            np.zeros(d),
            np.zeros((1, d)),
        )[0]
        assert got["wcw"][k] == float(cone > 1e-9)
        # kappa (eq. 22) does not involve the actuators: from M and N directly.
        p = np.einsum("ij,jab->iab", m_inv, dyn.N[k])
        want_kappa = np.sqrt(sum(np.max(np.abs(np.linalg.eigvalsh(pi))) ** 2 for pi in p))
        assert got["kappa"][k] == pytest.approx(want_kappa, rel=1e-10)
    # Three cables alone never close a 3-DoF robot's wrench set (that takes d + 1 = 4
    # directions); with the actuators they do at some of these poses, not at all.
    assert got["wcw"].tolist() == [1.0, 1.0, 0.0]


def test_hybrid_capacity_margin_has_the_actuators() -> None:
    """Capacity margin (eq. 5) of W = {-L^T f + S tau} for a box of desired wrenches."""
    robot = hybrid()
    q = np.array([[0.1, 0.2, -0.3], [-0.3, 0.1, 0.4]])
    box = cablecap.box([2.0, 1.0, 0.5])
    got = cablecap.capacity_margin(robot, q, box)
    dyn = cablecap.dynamics(robot, q)
    lo = np.concatenate([robot.f_min, TAU_MIN])
    hi = np.concatenate([robot.f_max, TAU_MAX])
    units = np.eye(3)[:, [0, 1]]
    for k in range(len(q)):
        gens = np.hstack([-dyn.L[k].T, units])
        want = hull_signed_distance(gens, lo, hi, np.zeros(3), box).min()
        assert got[k] == pytest.approx(want, rel=0, abs=1e-9 * 100)


def test_actuator_bounds_validated_and_round_trip(tmp_path: Path) -> None:
    robot = hybrid()
    assert load(save(robot, tmp_path / "hybrid.toml")) == robot
    doubled = load(tmp_path / "hybrid.toml", tau_max=[10.0, 3.0])
    assert doubled.joint_actuators == ((0, -10.0, 10.0), (1, -3.0, 3.0))
    with pytest.raises(LoadError, match="tau_max needs 1 or 2 values"):
        load(tmp_path / "hybrid.toml", tau_max=[1.0, 2.0, 3.0])
    # The command line's --tau-max (one value for all, or one per actuated coordinate).
    assert load_model(str(tmp_path / "hybrid.toml"), tau_max="10,3") == doubled
    assert load_model(str(tmp_path / "hybrid.toml"), tau_max="7").joint_actuators[1] == (1, -7, 7)
    with pytest.raises(InputError, match="has no actuated joint"):
        load_model("paper-planar", tau_max="1")
    with pytest.raises(ModelError, match="needs both tau_min and tau_max"):
        Link("l", "R_Y", tau_max=(1.0,))
    with pytest.raises(ModelError, match="tau_min .* exceeds tau_max"):
        Link("l", "R_Y", tau_min=(2.0,), tau_max=(1.0,))


@pytest.mark.skipif(not MORE.is_dir(), reason=f"no {MORE}")
def test_caspr_actuated_joints_load_unbounded() -> None:
    """FASTKIT_Planar's actuated joints (PLANAR_XY and P_X, 4 coordinates): without bounds
    their actuators are unbounded (CASPR's meaning); with tau_max, bounded by it."""
    bodies = MORE / "HCDM" / "FASTKIT_Planar" / "FASTKIT_Planar_bodies.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        free = load(bodies)
        robot = load(bodies, tau_max=[40.0, 40.0, 5.0, 20.0])
    assert free.joint_actuators == tuple((j, -np.inf, np.inf) for j in range(4))
    assert free.unbounded_coordinates == (0, 1, 2, 3)
    assert robot.unbounded_coordinates == ()
    assert robot.joint_actuators == (
        (0, -40.0, 40.0),
        (1, -40.0, 40.0),
        (2, -5.0, 5.0),
        (3, -20.0, 20.0),
    )
    n_actuated = len(re.findall(r'actuated="true"', bodies.read_text()))
    assert sum(lk.actuated for lk in robot.links) == n_actuated == 2
