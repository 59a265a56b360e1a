"""Degenerate poses (issue: reliability): rank-deficient L, parallel generators, the origin
exactly on the boundary, zero-length cables — handled and flagged, never a crash."""

from __future__ import annotations

import numpy as np

import cablecap
from cablecap import Attachment, Cable, Link, Robot
from oracles import hull_signed_distance

ZERO_INERTIA = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def point_robot(bases: list[tuple[float, float, float]], gravity=(0.0, 0.0, -9.81), f_min=0.0):
    """A 1 kg point mass moving in the XZ plane (P_XZ), one cable to each base point."""
    link = Link("mass", "P_XZ", mass=1.0, inertia=ZERO_INERTIA)
    cables = tuple(
        Cable(f"c{i}", (Attachment(0, b), Attachment(1, (0.0, 0.0, 0.0))), f_min, 50.0)
        for i, b in enumerate(bases)
    )
    return Robot("point", (link,), cables, gravity=gravity)


def test_rank_deficient_jacobian_gives_a_flat_set() -> None:
    # Every base point on the x axis and the mass on it too: all cable directions are +-x,
    # L has rank 1 < d = 2, A_a is a segment: no interior, so SEACM <= 0 and not PCW.
    robot = point_robot([(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (2.0, 0.0, 0.0)], gravity=(0, 0, 0))
    q = np.array([0.3, 0.0])
    assert np.linalg.matrix_rank(cablecap.dynamics(robot, q).L) == 1
    out = cablecap.evaluate(robot, q, ("seacm", "pcw", "wcw"))
    assert out["seacm"] <= 0.0
    assert out["pcw"] == 0.0 and out["wcw"] == 0.0


def test_parallel_generators_match_the_hull_oracle() -> None:
    # Base points on one ray from the mass: two cables pull in exactly the same direction.
    robot = point_robot([(-1.0, 0.0, 1.0), (-2.0, 0.0, 2.0), (1.0, 0.0, 1.0), (0.0, 0.0, -1.0)])
    q = np.array([0.0, 0.0])
    d = cablecap.dynamics(robot, q)
    gens = -np.linalg.inv(d.M) @ d.L.T
    assert abs(gens[0, 0] * gens[1, 1] - gens[1, 0] * gens[0, 1]) < 1e-12  # parallel indeed
    centre = -np.linalg.inv(d.M) @ d.G
    expected = hull_signed_distance(gens, robot.f_min, robot.f_max, centre, np.zeros((1, 2)))[0]
    np.testing.assert_allclose(cablecap.seacm(robot, q), expected, rtol=1e-10, atol=1e-12)


def test_origin_exactly_on_the_boundary() -> None:
    # No gravity, f_min = 0 and both cables pulling upwards: f = 0 gives a = 0, a corner of
    # A_a. The SEACM is exactly 0: in the SW (eq. 18) but not in the PCW (eq. 17).
    robot = point_robot([(-1.0, 0.0, 1.0), (1.0, 0.0, 1.0)], gravity=(0, 0, 0))
    out = cablecap.evaluate(robot, np.array([0.1, 0.2]), ("seacm", "sw", "pcw"))
    assert out["seacm"] == 0.0
    assert out["sw"] == 1.0 and out["pcw"] == 0.0


def test_zero_length_cable_is_flagged_in_the_dataset() -> None:
    robot = cablecap.robots.paper_spatial()
    # Platform corner (-0.15, -0.1, 0.05) meets base point (0, 0, 1) at x=0.15, y=0.1, z=0.95.
    grid = cablecap.make_grid(
        robot,
        {"x": (0.10, 0.20, 0.05), "y": (0.05, 0.15, 0.05), "z": (0.90, 1.0, 0.05)},
        fixed={"a": 0.0, "b": 0.0, "c": 0.0},
    )
    ds = cablecap.evaluate_grid(robot, grid, ("seacm", "kappa", "sw", "wcw", "mcs"))
    bad = ds.sel(x=0.15, y=0.1, z=0.95, method="nearest")
    assert not bool(bad.valid) and np.isnan(float(bad.seacm))
    assert not bool(bad.sw) and not bool(bad.wcw) and float(bad.mcs) == 0.0
    assert int((~ds.valid).sum()) == 1  # only that pose


def test_set_flat_in_two_directions_is_basis_free() -> None:
    """A zonotope of rank 2 in R^4 (flat in two directions): the SVD's null basis is any
    rotation of the null space, picked by rounding. The origin's signed distance is minus
    its Euclidean distance to the set (here its projection on the affine hull lies inside
    the set, so that is the distance to the hull), computed by a bounded least squares;
    it is the same under rotations of the whole picture, which rotate the SVD's basis."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(5)
    plane = np.linalg.qr(rng.normal(size=(4, 4)))[0]
    gens = plane[:, :2] @ rng.normal(size=(2, 5))  # rank 2
    lo, hi = np.zeros(5), np.ones(5)
    # The centre: the set's midpoint, moved off the plane by a known vector.
    off = plane[:, 2:] @ np.array([0.3, -0.4])
    centre = -gens @ (lo + hi) / 2 + off
    fit = lsq_linear(gens, -centre, bounds=(lo, hi), tol=1e-15)
    reference = -np.linalg.norm(gens @ fit.x + centre)
    np.testing.assert_allclose(reference, -0.5, rtol=1e-12)  # |off|: the hull's distance
    for _ in range(5):
        rot = np.linalg.qr(rng.normal(size=(4, 4)))[0]
        got = cablecap.sets.distance_to_zonotope(rot @ gens, lo, hi, rot @ centre, np.zeros((1, 4)))
        np.testing.assert_allclose(got, [reference], rtol=1e-12)
