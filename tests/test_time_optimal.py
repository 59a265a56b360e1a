"""Exact time-optimal path scaling (cablecap.timeopt) against independent references.

- toppra (H. Pham's TOPP-RA package, its own a/b/c from an inverse-dynamics callback and
  its own 2-variable LPs): the same traversal time and controllable sets on both
  discretizations, the paper's paths, a curved path, given boundary speeds and an external
  wrench;
- the conservative task scaling of the paper (eq. 21): never faster;
- W's facets through cablecap's capacity margin (the general construction, not the facets
  the passes used): every step's wrench in W, and on its boundary;
- a simulation (cablecap.simulate) of the motion: the robot follows the path.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint
from scipy.interpolate import CubicSpline

import cablecap
from cablecap import InputError, simulate
from cablecap.paths import profile, task_scaling
from cablecap.report import PATHS_DEG
from cablecap.sets import facets
from cablecap.timeopt import ACTIVE_RTOL, TimeOptimal, time_optimal

PLANAR = cablecap.robots.paper_planar()
PATHS = {name: np.deg2rad(np.asarray(w)) for name, w in PATHS_DEG.items()}
#: A curved path (q'' != 0) inside the static workspace (SEACM >= 22 along it).
CURVED = np.deg2rad([(-60.0, 60.0), (0.0, 30.0), (60.0, -60.0)])
N = 301  # the report's grid along the paths


@pytest.fixture(scope="module")
def optimal() -> dict[str, TimeOptimal]:
    return {name: time_optimal(PLANAR, w, N, with_forces=False) for name, w in PATHS.items()}


def _size(robot: cablecap.Robot, q: np.ndarray) -> np.ndarray:
    """Radius bound of W(q), sum_j |L_j| max |f_j|: the scale of its rounding errors."""
    d = cablecap.dynamics(robot, q)
    bound = np.maximum(np.abs(d.f_min), np.abs(d.f_max))
    return np.sum(np.linalg.norm(d.L, axis=-1) * bound, axis=-1)


def _toppra(
    robot: cablecap.Robot,
    waypoints: np.ndarray,
    grid: np.ndarray,
    scheme: str,
    sd_start: float = 0.0,
    sd_end: float = 0.0,
    w_ext: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """toppra's traversal time and controllable sets ``(n, 2)`` of x = sd^2 on the same
    path (toppra's own not-a-knot spline through the same waypoints) and grid, with
    W's facets as the polyhedral constraint F w <= g of the inverse dynamics w."""
    periodic = np.asarray(robot.periodic)
    unwrapped = np.where(periodic, np.unwrap(waypoints, axis=0), waypoints)
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(unwrapped, axis=0), axis=1))])
    path = toppra.SplineInterpolator(knots, unwrapped)
    ext = np.zeros(robot.dof) if w_ext is None else w_ext

    @functools.cache
    def terms(key: tuple[float, ...]) -> tuple[np.ndarray, ...]:
        d = cablecap.dynamics(robot, np.array(key)[None])
        h = facets(-np.swapaxes(d.L, -1, -2), d.f_min, d.f_max)
        rows = np.where(h.valid[0][:, None], h.normals[0], 0.0)
        return d.M[0], d.N[0], d.G[0], rows, np.where(h.valid[0], h.offsets[0], 1.0)

    def inv_dyn(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        mass, christoffel, gravity, _, _ = terms(tuple(q))
        return mass @ qdd + np.einsum("j,ijk,k->i", qd, christoffel, qd) + gravity + ext

    kind = {
        "collocation": toppra.constraint.DiscretizationType.Collocation,
        "interpolation": toppra.constraint.DiscretizationType.Interpolation,
    }[scheme]
    constraint = toppra.constraint.SecondOrderConstraint(
        inv_dyn,
        lambda q: terms(tuple(q))[3],
        lambda q: terms(tuple(q))[4],
        dof=robot.dof,
        discretization_scheme=kind,
    )
    algo = toppra.algorithm.TOPPRA([constraint], path, gridpoints=grid, solver_wrapper="seidel")
    trajectory = algo.compute_trajectory(sd_start, sd_end)
    assert trajectory is not None, "toppra found no parametrization"
    return float(trajectory.duration), algo.problem_data.K


@pytest.mark.parametrize("scheme", ["interpolation", "collocation"])
@pytest.mark.parametrize("name", list(PATHS))
def test_agrees_with_toppra(name: str, scheme: str) -> None:
    ours = time_optimal(PLANAR, PATHS[name], N, scheme=scheme, with_forces=False)
    duration, k_sets = _toppra(PLANAR, PATHS[name], ours.s, scheme)
    # Issue 11 asks for 1e-3; both solve the same discretized problem exactly (measured
    # ~1e-9: toppra's LPs stop at their own tolerances).
    assert ours.duration == pytest.approx(duration, rel=1e-6)
    np.testing.assert_allclose(ours.controllable**2, k_sets, rtol=1e-6, atol=1e-6)


def test_curved_path_boundary_speeds_and_external_wrench_agree_with_toppra() -> None:
    """q'' != 0 (the M q'' term), moving ends and a constant external wrench."""
    w_ext = np.array([0.5, -1.0])
    ours = time_optimal(PLANAR, CURVED, N, sd_start=3.0, sd_end=1.0, w_ext=w_ext, with_forces=False)
    assert np.abs(ours.ddq).max() > 0.2
    assert ours.sd[0] == 3.0 and ours.sd[-1] == 1.0
    duration, k_sets = _toppra(PLANAR, CURVED, ours.s, "interpolation", 3.0, 1.0, w_ext)
    assert ours.duration == pytest.approx(duration, rel=1e-6)
    np.testing.assert_allclose(ours.controllable**2, k_sets, rtol=1e-6, atol=1e-6)


def test_faster_than_the_conservative_task_scaling(optimal: dict[str, TimeOptimal]) -> None:
    """The conservative profile keeps the acceleration in the ball inscribed in A_a (eq. 21,
    Fig. 9), a subset of what W allows; here without the MCS cap (which only slows it
    further), on the same arc-length grid and poses."""
    for name, w in PATHS.items():
        p = profile(PLANAR, w, n=N)
        conservative = task_scaling(p.s.values, p.seacm.values, p.kappa.values, p.curvature.values)
        exact = optimal[name]
        np.testing.assert_allclose(exact.s, p.s.values, rtol=0, atol=1e-12)
        np.testing.assert_allclose(exact.q, p.q.values, rtol=0, atol=1e-12)
        assert exact.duration <= conservative.duration
        assert np.all(exact.sd >= conservative.speed - 1e-9)


@pytest.mark.parametrize("scheme", ["interpolation", "collocation"])
def test_every_step_is_on_the_boundary_of_W(scheme: str, optimal: dict[str, TimeOptimal]) -> None:
    """At each step the needed wrench, recomputed here from the motion (M qddot + C + G),
    lies in W and on a facet (capacity margin 0 within 1e-6 of W's size), checked by the
    capacity margin's general construction. A step without an active facet is one where
    the profile joins the braking curve: its next point is on the controllable set's top."""
    for name, w in PATHS.items():
        res = (
            optimal[name]
            if scheme == "interpolation"
            else time_optimal(PLANAR, w, N, scheme=scheme, with_forces=False)
        )
        d = cablecap.dynamics(PLANAR, res.q)
        need = np.einsum("nij,nj->ni", d.M, res.qddot) + d.coriolis(res.qdot) + d.G
        margin = cablecap.capacity_margin(PLANAR, res.q, need[:, None, :])
        if scheme == "interpolation":
            # Step i also holds at its end: sdd_i with the speed of point i+1.
            qdd_end = res.dq[1:] * res.sdd[:-1, None] + res.ddq[1:] * res.sd[1:, None] ** 2
            end = np.einsum("nij,nj->ni", d.M[1:], qdd_end)
            end += np.einsum("nj,nijk,nk->ni", res.qdot[1:], d.N[1:], res.qdot[1:]) + d.G[1:]
            at_end = cablecap.capacity_margin(PLANAR, res.q[1:], end[:, None, :])
            margin = np.append(np.minimum(margin[:-1], at_end), margin[-1])
        tol = ACTIVE_RTOL * _size(PLANAR, res.q)
        np.testing.assert_allclose(res.slack, margin, rtol=0, atol=1e-9 * tol.max())
        assert np.all(margin >= -tol)
        steps = np.arange(N - 1)  # the last point's speed is the end condition
        on_facet = np.abs(margin[steps]) <= tol[steps]
        np.testing.assert_array_equal(on_facet, res.active[steps])
        joins = steps[~on_facet]
        np.testing.assert_array_equal(res.successor[joins], True)
        np.testing.assert_allclose(res.sd[joins + 1], res.controllable[joins + 1, 1], rtol=1e-12)
        assert joins.size <= 1  # one accelerate-brake switch on these paths


def test_guide_example_and_its_forces() -> None:
    """The user guide's example runs as written and gives what its comment says; the cable
    forces along its profile lie within their bounds and produce the needed wrench."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "guide.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    (block,) = [b for b in blocks if "time_opt" in b and "PATHS_DEG" in b]
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    res = namespace["best"]
    assert (round(res.duration, 3), round(res.sd.max(), 1)) == (0.471, 23.5)
    d = cablecap.dynamics(PLANAR, res.q)
    need = np.einsum("nij,nj->ni", d.M, res.qddot) + d.coriolis(res.qdot) + d.G
    made = -np.einsum("nmd,nm->nd", d.L, res.forces)
    assert np.all(res.forces >= d.f_min) and np.all(res.forces <= d.f_max)
    np.testing.assert_allclose(np.linalg.norm(made - need, axis=1), res.residual, atol=1e-12)
    assert np.all(res.residual <= 1e-6 * _size(PLANAR, res.q))


def test_simulation_follows_the_path(optimal: dict[str, TimeOptimal]) -> None:
    """Forward dynamics (eq. 1, RK4, forces re-chosen within bounds at every stage) with the
    profile's acceleration as the desired one, both paths at once. The integrator steps
    on the profile's grid times, two steps per grid step (sdd jumps at grid times; between
    them the controller's stages sample the motion inside each step), feed-forward only:
    the time-optimal motion leaves no room for feedback."""
    refs = list(optimal.values())
    times = np.stack([r.t for r in refs])
    q, v = np.stack([r.q[0] for r in refs]), np.stack([r.qdot[0] for r in refs])
    error, residual, sub = 0.0, 0.0, 2
    for i in range(N - 1):
        start = times[:, i]

        def desired(
            t: np.ndarray, qq: np.ndarray, vv: np.ndarray, i: int = i, start: np.ndarray = start
        ) -> np.ndarray:
            ahead = zip(refs, start + t, strict=True)
            return np.stack([r.at(tk, step=i).qddot for r, tk in ahead])

        step = (times[:, i + 1] - start) / sub
        traj = simulate(PLANAR, q, v, step, sub, desired, record_forces=False)
        q, v = traj.q[-1], traj.qdot[-1]
        residual = max(residual, float(traj.residual.max()))
        # Every state the integrator reached (each robot at its own times) against the path.
        for k, r in enumerate(refs):
            off = traj.q[1:, k] - r.at(start[k] + traj.t[1:, k], step=i).q
            error = max(error, float(np.abs((off + np.pi) % (2 * np.pi) - np.pi).max()))
    assert error < 1e-4  # measured 3.3e-5 rad (Path 1), 1e-14 (Path 2)
    # Between grid points the wrench may leave W by a second-order amount in ds: what the
    # cables then could not produce is the residual (measured 0.08 N of W's ~600 N).
    assert residual <= 1e-3 * _size(PLANAR, np.stack([r.q[0] for r in refs])).min()
    np.testing.assert_allclose(v, 0.0, atol=1e-4)  # at rest at the end


def test_motion_at_times(optimal: dict[str, TimeOptimal]) -> None:
    """``at`` reproduces the grid and is the derivative chain of its own pose (central
    differences in time, inside steps)."""
    res = optimal["Path 1"]
    grid = res.at(res.t[:-1])
    np.testing.assert_allclose(grid.q, res.q[:-1], atol=1e-12)
    np.testing.assert_allclose(grid.qdot, res.qdot[:-1], atol=1e-9)
    np.testing.assert_allclose(grid.qddot, res.qddot[:-1], atol=1e-9)
    mid = 0.5 * (res.t[:-1] + res.t[1:])
    h = 1e-6 * np.diff(res.t).min()
    ahead, behind, here = res.at(mid + h), res.at(mid - h), res.at(mid)
    unwrap = (ahead.q - behind.q + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(unwrap / (2 * h), here.qdot, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        (ahead.qdot - behind.qdot) / (2 * h), here.qddot, rtol=1e-5, atol=1e-4
    )
    assert res.at(2 * res.duration).q == pytest.approx(res.q[-1], abs=1e-12)


def test_a_spline_path_equals_its_waypoints() -> None:
    """A curve given as a callable (scipy's CubicSpline, with its breakpoints as the range)
    is the same problem as the waypoints it interpolates."""
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(CURVED, axis=0), axis=1))])
    spline = CubicSpline(knots, CURVED, axis=0)
    a = time_optimal(PLANAR, CURVED, N, with_forces=False)
    b = time_optimal(PLANAR, spline, N, with_forces=False)
    np.testing.assert_allclose(b.s, a.s, rtol=1e-14)
    np.testing.assert_allclose(b.sd, a.sd, rtol=1e-12, atol=1e-12)
    assert b.duration == pytest.approx(a.duration, rel=1e-12)
    assert np.all(np.isnan(a.forces)) and np.all(np.isnan(a.residual))


@pytest.mark.parametrize(
    ("path", "kwargs", "match"),
    [
        (np.zeros((1, 2)), {}, "waypoints must have shape"),
        (np.zeros((3, 3)), {}, "waypoints must have shape"),
        (np.array([[0.0, 0.1], [0.0, 0.1], [0.2, 0.3]]), {}, "waypoints 0 and 1 coincide"),
        (np.array([[0.0, np.nan], [0.2, 0.3]]), {}, "not finite"),
        (CURVED, {"scheme": "euler"}, "scheme must be one of"),
        (CURVED, {"sd_start": -1.0}, "sd_start must be"),
        (CURVED, {"sd_end": 1e4}, "sd_end = 10000 is outside"),
        (CURVED, {"s": [0.0, 0.2, 0.1]}, "strictly increasing"),
        (CURVED, {"w_ext": [1.0]}, "w_ext must be"),
        (lambda s, nu: np.zeros((len(s), 2)), {}, "needs the grid s"),
    ],
)
def test_bad_input_names_the_culprit(path: object, kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        time_optimal(PLANAR, path, N, with_forces=False, **kwargs)


def test_a_pose_no_speed_can_serve_is_refused() -> None:
    """Against a large external wrench no speed is feasible somewhere along Path 1 (the
    message names the first such point)."""
    with pytest.raises(InputError, match="no speed along the path is feasible at s = 3.375"):
        time_optimal(PLANAR, PATHS["Path 1"], N, w_ext=[1e4, -1e4], with_forces=False)


def test_a_grid_too_coarse_to_move_on_stalls() -> None:
    """Rest to rest on two grid points: x = sd^2 is linear on the one step, so it stays 0,
    and the motion never arrives (a time of inf, not an error)."""
    res = time_optimal(PLANAR, CURVED, 2, with_forces=False)
    np.testing.assert_array_equal(res.sd, 0.0)
    assert res.duration == np.inf
