"""Forward kinematics (cablecap.forward_kinematics): lengths -> pose.

Certificates: the pose of a pose's own cable lengths is that pose (to 1e-10, from a
perturbed start) on both paper robots and three CASPR robots (CAREX: two links, a
spherical joint and cables across both; NIST RoboCrane: six cables on six coordinates;
SpiderBot_UR3_Test: eight swivelling base pulleys); the Jacobian the iteration uses
equals central differences of :func:`cablecap.cable_lengths`; with noisy lengths the
estimate's error and misfit follow the reported covariance (chi-square on 256 samples);
batched calls equal single ones; starts are deterministic and their solutions distinct.

Every robot's program is compiled once, at 16 poses (every call here has at most 16
poses per compiled chunk), and the round trip is computed once per robot (module-scoped).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import jax
import numpy as np
import pytest

import cablecap
from cablecap import InputError, Robot, robots
from cablecap._batch import batched
from cablecap.caspr import initial_pose
from cablecap.kinematics import DISTINCT_TOL, _jacobian_last, search_box

SHARED = Path(__file__).resolve().parents[2] / "shared"
CASPR = SHARED / "caspr-models"
MORE = SHARED / "caspr-more"

#: Per CASPR robot: its bodies file and the half-widths of the box around its initial pose
#: the poses are drawn in (m and rad).
CASPR_ROBOTS = {
    "CAREX": (CASPR / "MCDM" / "CAREX" / "CAREX_bodies.xml", 0.3),
    "NIST_RoboCrane": (
        CASPR / "SCDM" / "spatial_manipulators" / "NIST_ROBOCRANE" / "NIST_RoboCrane_bodies.xml",
        (0.3, 0.3, 0.3, 0.1, 0.1, 0.1),
    ),
    "SpiderBot_UR3_Test": (
        MORE / "HCDM" / "SpiderBot_UR3_Test" / "SpiderBot_UR3_Test_bodies.xml",
        (0.3, 0.3, 0.3, 0.08, 0.08, 0.08),
    ),
}

#: Poses per robot (one compiled size: the ladder's 16).
POSES = 16


def _load(name: str) -> tuple[Robot, np.ndarray, np.ndarray]:
    """A robot, a pose in its workspace and the box half-widths to draw around it."""
    if name == "paper-planar":
        return robots.paper_planar(), np.zeros(2), np.array([0.8, 0.8])
    if name == "paper-spatial":
        centre = np.array([0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
        return robots.paper_spatial(), centre, np.array([0.25, 0.25, 0.25, 0.3, 0.3, 0.3])
    path, half = CASPR_ROBOTS[name]
    if not path.is_file():
        pytest.skip(f"no {path}")
    with warnings.catch_warnings():
        # SpiderBot's screw-drum pulleys load as fixed-outlet pulleys, with a warning.
        warnings.simplefilter("ignore")
        robot = cablecap.load(path)
        q0 = initial_pose(path)
    return robot, q0, np.broadcast_to(half, q0.shape).astype(float)


def central_jacobian(robot: Robot, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """``L (n, m, d)`` at poses ``q (n, d)`` by central differences of cable_lengths."""
    shifts = np.eye(robot.dof) * step
    plus = cablecap.cable_lengths(robot, q[:, None] + shifts)  # (n, d, m)
    minus = cablecap.cable_lengths(robot, q[:, None] - shifts)
    return np.swapaxes((plus - minus) / (2 * step), 1, 2)


def well_conditioned(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The first :data:`POSES` of the poses ``q`` where the lengths fix the pose: L's
    singular values within a factor 100 of each other (CAREX, drawn around its initial
    pose, has poses where two coordinates give the same lengths to 1e-16 and the pose is
    not unique)."""
    sv = np.linalg.svd(central_jacobian(robot, q), compute_uv=False)
    good = q[sv[:, -1] > 1e-2 * sv[:, 0]]
    assert len(good) >= POSES
    return good[:POSES]


NAMES = ["paper-planar", "paper-spatial", *CASPR_ROBOTS]


class RoundTrip:
    """One robot's poses, their lengths and the fit of them from perturbed starts."""

    def __init__(self, name: str, seed: int) -> None:
        self.robot, centre, half = _load(name)
        rng = np.random.default_rng(seed)
        self.q = well_conditioned(self.robot, centre + rng.uniform(-1, 1, (64, len(half))) * half)
        self.lengths = cablecap.cable_lengths(self.robot, self.q)
        self.start = self.q + rng.normal(0.0, 0.02, self.q.shape)
        # Leading axes (4, 4): the batch shape comes back.
        m, d = self.robot.n_cables, self.robot.dof
        self.fit = cablecap.forward_kinematics(
            self.robot, self.lengths.reshape(4, 4, m), self.start.reshape(4, 4, d), noise=1.0
        )


@pytest.fixture(scope="module", params=NAMES)
def trip(request: pytest.FixtureRequest) -> RoundTrip:
    return RoundTrip(request.param, seed=NAMES.index(request.param))


def test_the_lengths_of_a_pose_give_back_the_pose(trip: RoundTrip) -> None:
    d = trip.robot.dof
    assert np.all(np.isfinite(trip.lengths))
    fit = trip.fit
    assert fit.q.shape == (4, 4, d)
    assert fit.residual.shape == fit.converged.shape == fit.iterations.shape == (4, 4)
    assert fit.solutions.shape == (4, 4, 1, d)
    assert fit.covariance is not None and fit.covariance.shape == (4, 4, d, d)
    assert fit.converged.all()
    assert np.abs(fit.q.reshape(-1, d) - trip.q).max() < 1e-10
    assert fit.residual.max() < 1e-12
    assert (fit.iterations >= 1).all() and fit.iterations.max() < 20
    assert (fit.n_solutions == 1).all()
    np.testing.assert_array_equal(fit.solutions[..., 0, :], fit.q)


def test_the_jacobian_is_central_differences_of_the_lengths(trip: RoundTrip) -> None:
    """L^T L that the iteration ends with (the covariance's inverse, noise = 1) equals
    J^T J of central differences of cable_lengths at the fitted poses: a wrong Jacobian
    in the loop (a sign, a column, a chain-rule factor) fails here. Differences at 4 poses,
    step 1e-6: truncation ~1e-12 relative, rounding ~1e-10."""
    robot, d = trip.robot, trip.robot.dof
    q = trip.fit.q.reshape(-1, d)[:4]
    jac = central_jacobian(robot, q)
    jtj = np.einsum("nci,ncj->nij", jac, jac)
    cov = trip.fit.covariance
    assert cov is not None
    got = np.linalg.inv(cov.reshape(-1, d, d)[:4])
    scale = np.abs(jtj).max(axis=(1, 2), keepdims=True)
    np.testing.assert_allclose(got / scale, jtj / scale, atol=1e-7)


@pytest.mark.parametrize("name", ["paper-planar"])
def test_jacobian_matches_central_differences_entry_by_entry(name: str) -> None:
    """The Jacobian kernel itself, signs included (which J^T J cannot see), on the
    cheapest robot to compile: a wrong sign elsewhere fails the round trip (the pulleys'
    segments are checked against a construction in test_pulleys.py)."""
    robot, centre, half = _load(name)
    rng = np.random.default_rng(7)
    q = centre + rng.uniform(-1.0, 1.0, (4, robot.dof)) * half
    with jax.enable_x64(True):  # as the public functions run it (cablecap._jax.float64)
        jac = batched(robot, _jacobian_last, q)
    np.testing.assert_allclose(jac, central_jacobian(robot, q), atol=1e-8)


def test_noisy_lengths_follow_the_covariance() -> None:
    """paper-spatial (7 cables, 6 coordinates): lengths with N(0, sigma^2) errors. To first
    order the fit's error e is N(0, C), C = sigma^2 (L^T L)^-1, so sum e^T C^-1 e over 256
    samples is chi-square with 256 x 6 = 1536 degrees of freedom (mean 1536, sd 55), and
    the misfit ||r||^2 / sigma^2 is chi-square with 256 x (7 - 6) = 256 (sd 23). The bounds
    (+-15 % and +-30 %, about 4 sd) fail for a covariance off by a factor 1.4 or a fit that
    is not least squares."""
    robot = robots.paper_spatial()
    sigma = 1e-4
    rng = np.random.default_rng(2024)
    q = np.concatenate([rng.uniform(0.3, 0.7, (POSES, 3)), rng.uniform(-0.3, 0.3, (POSES, 3))], 1)
    exact = cablecap.cable_lengths(robot, q)
    chi2, misfit = 0.0, 0.0
    repeats = 16
    for _ in range(repeats):
        noisy = exact + rng.normal(0.0, sigma, exact.shape)
        fit = cablecap.forward_kinematics(robot, noisy, q, noise=sigma)
        assert fit.converged.all() and fit.covariance is not None
        err = fit.q - q
        chi2 += float(
            np.einsum("ni,ni->", err, np.linalg.solve(fit.covariance, err[..., None])[..., 0])
        )
        misfit += float(np.sum(fit.residual**2) / sigma**2)
    dof = repeats * POSES * robot.dof
    assert abs(chi2 / dof - 1.0) < 0.15, chi2 / dof
    assert abs(misfit / (repeats * POSES) - 1.0) < 0.3, misfit / (repeats * POSES)


def test_default_start_and_batched_equals_single() -> None:
    """From the default start (the midpoint of paper-spatial's limits) poses around the
    middle are found; a batched call equals one call per pose."""
    robot = robots.paper_spatial()
    home, low, high = search_box(robot)
    np.testing.assert_allclose(home, [0.5, 0.5, 0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(low, [0, 0, 0, -np.pi / 2, -np.pi / 2, -np.pi / 2])
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform(0.35, 0.65, (4, 3)), rng.uniform(-0.2, 0.2, (4, 3))], 1)
    lengths = cablecap.cable_lengths(robot, q)
    fit = cablecap.forward_kinematics(robot, lengths)
    assert fit.converged.all()
    assert np.abs(fit.q - q).max() < 1e-10
    for i in range(len(q)):
        one = cablecap.forward_kinematics(robot, lengths[i])
        assert one.q.shape == (6,) and one.residual.shape == ()
        np.testing.assert_allclose(one.q, fit.q[i], rtol=0, atol=1e-13)
        assert one.iterations == fit.iterations[i]


def test_starts_are_deterministic_and_their_solutions_distinct() -> None:
    """paper-planar from its default start (q = 0) with 4 starts: the same answer twice,
    the best solution first, solutions pairwise distinct and every one a fit."""
    robot = robots.paper_planar()
    rng = np.random.default_rng(11)
    q = rng.uniform(-1.0, 1.0, (4, 2))
    lengths = cablecap.cable_lengths(robot, q)
    a = cablecap.forward_kinematics(robot, lengths, starts=4)
    b = cablecap.forward_kinematics(robot, lengths, starts=4)
    np.testing.assert_array_equal(a.solutions, b.solutions)
    assert a.solutions.shape == (4, 4, 2) and a.solution_residuals.shape == (4, 4)
    assert a.residual.max() < 1e-12
    np.testing.assert_array_equal(a.solutions[:, 0], a.q)
    for i in range(len(q)):
        k = int(a.n_solutions[i])
        assert 1 <= k <= 4
        sols, res = a.solutions[i, :k], a.solution_residuals[i, :k]
        assert np.isnan(a.solutions[i, k:]).all() and np.isnan(a.solution_residuals[i, k:]).all()
        assert np.all(np.diff(res) >= 0)
        np.testing.assert_allclose(
            np.linalg.norm(cablecap.cable_lengths(robot, sols) - lengths[i], axis=-1),
            res,
            atol=1e-12,
        )
        for j in range(k):
            for jj in range(j):
                gap = np.abs(np.remainder(sols[j] - sols[jj] + np.pi, 2 * np.pi) - np.pi)
                assert gap.max() > DISTINCT_TOL


def test_a_start_without_a_jacobian_stops_there() -> None:
    """A start where a cable has zero length (its direction undefined, a NaN row of L)
    cannot be linearized: that pose stops at once, not converged; the others converge."""
    robot = robots.paper_spatial()
    # Cable 1 runs from (0, 0, 1) to the platform point (-0.15, -0.10, 0.05): zero length.
    bad = np.array([0.15, 0.10, 0.95, 0.0, 0.0, 0.0])
    good = np.array([0.5, 0.4, 0.6, 0.1, 0.0, -0.1])
    lengths = cablecap.cable_lengths(robot, np.stack([good, good]))
    fit = cablecap.forward_kinematics(robot, lengths, np.stack([bad, good + 0.01]))
    assert fit.converged.tolist() == [False, True]
    assert fit.iterations[0] == 0
    np.testing.assert_array_equal(fit.q[0], bad)


def test_bad_input_names_the_culprit() -> None:
    robot = robots.paper_planar()
    fine = np.ones(4)
    with pytest.raises(InputError, match="trailing size must be m = 4"):
        cablecap.forward_kinematics(robot, np.ones(3))
    with pytest.raises(InputError, match="not finite at index \\(1, 2\\) \\(cable 'cable 3'\\)"):
        cablecap.forward_kinematics(robot, [fine, [1.0, 1.0, np.nan, 1.0]])
    with pytest.raises(InputError, match="negative at index \\(3,\\) \\(cable 'cable 4'\\)"):
        cablecap.forward_kinematics(robot, [1.0, 1.0, 1.0, -0.5])
    with pytest.raises(InputError, match="lengths: expected numbers"):
        cablecap.forward_kinematics(robot, "long")
    with pytest.raises(InputError, match="q0: trailing size must be d = 2"):
        cablecap.forward_kinematics(robot, fine, np.zeros(3))
    with pytest.raises(InputError, match="q0: not finite"):
        cablecap.forward_kinematics(robot, fine, [0.0, np.inf])
    with pytest.raises(InputError, match="does not broadcast"):
        cablecap.forward_kinematics(robot, np.ones((2, 4)), np.zeros((3, 2)))
    for starts in (0, 1.5, True):
        with pytest.raises(InputError, match="starts: expected a positive integer"):
            cablecap.forward_kinematics(robot, fine, starts=starts)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="max_iter: expected a positive integer"):
        cablecap.forward_kinematics(robot, fine, max_iter=0)
    for noise in (-1.0, np.nan, "big"):
        with pytest.raises(InputError, match="noise: expected"):
            cablecap.forward_kinematics(robot, fine, noise=noise)  # type: ignore[arg-type]
