"""SEACM bounds for sets too large to enumerate (cablecap.bounds), and the dispatch to them.

The oracle is a brute-force enumeration written here: every (d-1)-subset of the generators,
its normal the null vector of an SVD (not the QR of cablecap.sets), and the facet value
h(+-n) = +-n.c0 + sum_i max(0, +-n.x_i) -- the definition of the SEACM (eq. 9) as the
minimum over facets of the signed distance of the origin.
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from typer.testing import CliRunner

import cablecap
from cablecap import bounds
from cablecap.cli import app

RTOL = 1e-10  # the degeneracy threshold of cablecap.sets.DEFAULT_RTOL, as a literal


def brute_force_seacm(gens: np.ndarray, lo: np.ndarray, hi: np.ndarray, c: np.ndarray) -> float:
    d, m = gens.shape
    x = gens * (hi - lo)
    c0 = c + gens @ lo
    unit = x / np.linalg.norm(x, axis=0)
    best = math.inf
    for subset in itertools.combinations(range(m), d - 1):
        u, sv, _ = np.linalg.svd(unit[:, subset], full_matrices=True)
        if np.prod(sv) <= RTOL:  # the subset's (d-1)-volume
            continue
        n = u[:, -1]
        for sign in (1.0, -1.0):
            best = min(best, sign * n @ c0 + np.maximum(sign * n @ x, 0.0).sum())
    return best


def random_set(rng: np.random.Generator, d: int, m: int, spread: float) -> tuple[np.ndarray, ...]:
    gens = rng.standard_normal((d, m))
    lo = rng.uniform(0.0, 1.0, m)
    hi = lo + rng.uniform(0.5, 3.0, m)
    # The set's midpoint c + G (lo + hi) / 2 ``spread`` mean extents from 0, randomly.
    way = rng.standard_normal(d)
    reach = spread * np.linalg.norm(gens * (hi - lo), axis=0).mean()
    centre = reach * way / np.linalg.norm(way) - gens @ (lo + hi) / 2
    return gens, lo, hi, centre


# Three sets per (d, m), from the origin well inside (spread 0.1: a positive SEACM) to
# outside (spread 10: negative), m from d + 2 (the smallest scan) to 12.
CASES = [(d, m) for d in range(3, 7) for m in (d + 2, 12)]


@pytest.mark.parametrize(("d", "m"), CASES)
def test_bounds_bracket_and_local_search_finds_the_exact_value(d: int, m: int) -> None:
    rng = np.random.default_rng(100 * d + m)
    signs = []
    for spread in (0.1, 1.0, 10.0):
        gens, lo, hi, centre = random_set(rng, d, m, spread)
        exact = brute_force_seacm(gens, lo, hi, centre)
        lower, upper = bounds.zonotope_bounds(gens, lo, hi, centre)
        tol = 1e-9 * max(1.0, abs(exact))
        assert lower <= exact + tol
        assert upper == pytest.approx(exact, abs=tol)  # the local search reaches the minimum
        if spread == 0.1:  # well inside: the inscribed ball certifies a positive SEACM
            assert lower > 0
        signs.append(np.sign(exact))
    assert 1.0 in signs and -1.0 in signs  # both sides of the boundary were tested


def test_bounds_are_batched_and_deterministic() -> None:
    rng = np.random.default_rng(7)
    sets = [random_set(rng, 4, 9, 1.0) for _ in range(3)]
    stacked = [np.stack(parts) for parts in zip(*sets, strict=True)]
    lower, upper = bounds.zonotope_bounds(*stacked)
    assert lower.shape == upper.shape == (3,)
    for k, one in enumerate(sets):
        alone = bounds.zonotope_bounds(*one)
        assert (float(alone[0]), float(alone[1])) == (lower[k], upper[k])
    again = bounds.zonotope_bounds(*stacked)
    assert np.array_equal(again[0], lower) and np.array_equal(again[1], upper)


def test_flat_set_is_exact() -> None:
    """Generators in the plane z = 0 (rank 2 in R^3): the enumeration's value is the
    origin's distance to that plane, negated (cablecap.sets.Facets' null rows)."""
    rng = np.random.default_rng(3)
    gens = np.vstack([rng.standard_normal((2, 6)), np.zeros((1, 6))])
    lo, hi = np.zeros(6), np.ones(6)
    centre = np.array([0.1, -0.2, 0.7])
    lower, upper = bounds.zonotope_bounds(gens, lo, hi, centre)
    assert lower == upper == pytest.approx(-0.7, abs=1e-12)


def test_undefined_set_is_nan() -> None:
    gens = np.ones((3, 6))
    gens[1, 2] = np.nan
    lower, upper = bounds.zonotope_bounds(gens, np.zeros(6), np.ones(6), np.zeros(3))
    assert np.isnan(lower) and np.isnan(upper)


def test_positively_spanning_matches_a_convex_hull() -> None:
    """The LP's answer against the origin strictly inside the hull of {G f : f in [0, 1]^m}
    (2^m corners, scipy's ConvexHull)."""
    rng = np.random.default_rng(11)
    corners = np.array(list(itertools.product((0.0, 1.0), repeat=5)))
    answers = []
    for _ in range(12):
        gens = rng.standard_normal((3, 5)) + rng.uniform(0.0, 1.5) * np.array([[1.0], [0], [0]])
        hull = ConvexHull(corners @ gens.T)
        inside = bool(np.all(hull.equations[:, -1] < -1e-9 * np.abs(gens).max()))
        got = bool(bounds.positively_spanning(gens))
        assert got == inside
        answers.append(got)
    assert any(answers) and not all(answers)
    assert not bounds.positively_spanning(np.array([[1.0, 0.0, -1.0], [0.0, 1.0, 0.0]]))


def test_estimate_counts_subsets_and_picks_the_method() -> None:
    assert bounds.estimate(4, 8, poses=5).subsets == 5 * len(
        list(itertools.combinations(range(8), 3))
    )
    # BioBiped (9 DoF, 18 cables): C(18, 8) = 43,758 subsets, enumerated; SJTUSnake (24 DoF,
    # 36 cables): C(36, 23) = 2,310,789,600, bounded.
    assert bounds.estimate(9, 18).method == bounds.EXACT
    snake = bounds.estimate(24, 36)
    assert snake.subsets_per_pose == 2_310_789_600 and snake.method == bounds.BOUNDS


# Poses of the paper's planar robot (d = 2, m = 4: a scan), inside and outside the SW.
POSES = np.deg2rad([[0.0, 150.0], [-139.0, -170.0], [60.0, -140.0], [0.0, 0.0]])


def test_robot_dispatch_to_bounds_equals_the_enumeration(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = cablecap.robots.paper_planar()
    exact = cablecap.evaluate(robot, POSES, ("seacm", "wcw"))
    exact_bounds = cablecap.seacm_bounds(robot, POSES)
    assert exact_bounds.method == bounds.EXACT
    assert np.array_equal(exact_bounds.lower, exact["seacm"])
    assert np.array_equal(exact_bounds.upper, exact["seacm"])
    monkeypatch.setattr(bounds, "ENUMERATION_LIMIT", 0)
    assert cablecap.metrics.work_estimate(robot).method == bounds.BOUNDS
    got = cablecap.seacm_bounds(robot, POSES)
    assert got.method == bounds.BOUNDS
    tol = 1e-9 * np.abs(exact["seacm"]).max()
    assert np.all(got.lower <= exact["seacm"] + tol)
    np.testing.assert_allclose(got.upper, exact["seacm"], rtol=0, atol=tol)
    assert np.all(got.gap >= 0)
    assert np.sign(exact["seacm"]).tolist().count(-1.0) >= 1  # an outside pose among them
    via_evaluate = cablecap.evaluate(robot, POSES, ("seacm", "wcw"))
    np.testing.assert_allclose(via_evaluate["seacm"], exact["seacm"], rtol=0, atol=tol)
    assert np.array_equal(via_evaluate["wcw"], exact["wcw"])


def test_cli_pose_names_the_bounds(monkeypatch: pytest.MonkeyPatch) -> None:
    """The exact method's line is checked in test_cli.test_pose_text_output."""
    monkeypatch.setattr(bounds, "ENUMERATION_LIMIT", 0)
    bounded = CliRunner().invoke(app, ["pose", "paper-planar", "--q", "0,150", "--deg"])
    assert bounded.exit_code == 0, bounded.output
    gap = re.search(r"method: bounds \(facet local search, gap (\S+)\)", bounded.stdout)
    assert gap is not None, bounded.stdout
    assert re.search(r"seacm\s+141\.9", bounded.stdout)  # published: 141.91 rad/s^2
    assert float(gap.group(1)) >= 0


def test_facet_kernels_refuse_what_they_cannot_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    """The general facet kernel would hold all C(m, d-1) normals at once: above the limit
    the analyses that need it refuse before allocating, naming the robot and the count."""
    robot = cablecap.robots.paper_planar()
    monkeypatch.setattr(bounds, "ENUMERATION_LIMIT", 0)
    q = POSES[0]
    calls = [
        lambda: cablecap.seacm(robot, q, w_ext=1.0),
        lambda: cablecap.acm(robot, q, np.zeros(2)),
        lambda: cablecap.capacity_margin(robot, q, np.zeros((1, 2))),
        lambda: cablecap.wrench_feasibility(robot, q, np.zeros((1, 2))),
    ]
    for call in calls:
        with pytest.raises(cablecap.InputError, match=r"'paper-planar'.*C\(4, 1\) = 4 facet"):
            call()
