"""Metrics (cablecap.metrics) against the paper's published numbers and independent
constructions.

- The planar robot's 1-degree workspace reproduces Section 5.2 (docs/reproduction.md table).
- SEACM and ACM equal the signed distance from the 2^m-corner convex hull of A_a (eq. 7),
  built here from the dynamics terms; the capacity margin likewise for W_a (eq. 3).
- kappa bounds ||M^-1 C|| (eq. 11, 22), checked on random q, qdot (hypothesis).
- Eq. (12), the external-wrench contraction (footnote b), static-equilibrium duality, and
  wrench closure against a linear program.
- Batched calls equal loops of single-pose calls; zero-length cables; bad input.

:func:`planar_grid` computes the published 360 x 360 grid once per session; the
workspace and MCS tests import it from here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.optimize import linprog

import cablecap
import cablecap._batch as _batch
from cablecap import metrics
from cablecap.robots import paper_planar, paper_spatial
from cablecap.workspace import volume_fraction
from grids import planar_grid
from oracles import hull_signed_distance

PLANAR = paper_planar()
SPATIAL = paper_spatial()
ROBOTS = {"planar": PLANAR, "spatial": SPATIAL}

pytestmark = pytest.mark.usefixtures("one_pose_per_compiled_call")


def random_q(robot: cablecap.Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses spread over the planar joint space, or inside the spatial robot's frame at
    small rotations (where both signs of SEACM and of wrench closure occur)."""
    if robot.dof == 2:
        return rng.uniform(-math.pi, math.pi, size=(n, 2))
    xyz = rng.uniform(0.3, 0.7, size=(n, 3))
    abc = rng.uniform(-0.15, 0.15, size=(n, 3))
    return np.concatenate([xyz, abc], axis=1)


def accel_set(robot: cablecap.Robot, q: np.ndarray, qdot: np.ndarray | None = None):
    """A_a(q, qdot) (eq. 7) from the dynamics terms: generators -M^-1 L^T, bounds, centre
    -M^-1 (C + G), and M^-1 itself. Single pose."""
    dyn = cablecap.dynamics(robot, q)
    m_inv = np.linalg.inv(dyn.M)
    rhs = dyn.G if qdot is None else dyn.G + dyn.coriolis(np.asarray(qdot, dtype=float))
    return -m_inv @ dyn.L.T, robot.f_min, robot.f_max, -m_inv @ rhs, m_inv


def extent(gens: np.ndarray, hi: np.ndarray) -> float:
    """Size of the zonotope {gens f : 0 <= f <= hi}: the scale of absolute tolerances."""
    return float(np.linalg.norm(gens, axis=0) @ hi)


# --------------------------------------------------------------------------------------
# The published planar numbers (paper Section 5.2; docs/reproduction.md table)
# --------------------------------------------------------------------------------------


def test_published_workspace_fractions() -> None:
    ds = planar_grid()
    assert ds.sw.shape == (360, 360)
    # Published: SW 87.1 %, WCW 67.4 % of the joint space (Section 5.2, Fig. 6).
    assert round(100 * volume_fraction(ds.sw), 1) == 87.1
    assert round(100 * volume_fraction(ds.wcw), 1) == 67.4
    assert bool(ds.valid.all())


def test_published_seacm_at_q2() -> None:
    # Published: SEACM 141.91 rad/s^2 at q2 = (0, 150) deg (Section 5.2, Fig. 7b).
    value = metrics.seacm(PLANAR, np.deg2rad([0.0, 150.0]))
    assert value.shape == ()
    assert round(float(value), 2) == 141.91


def _argmax_deg(da: xr.DataArray) -> tuple[float, float]:
    i, j = np.unravel_index(int(np.argmax(da.values)), da.shape)
    return (
        round(float(np.rad2deg(da.q1.values[i]))),
        round(float(np.rad2deg(da.q2.values[j]))),
    )


def test_published_seacm_maximum() -> None:
    ds = planar_grid()
    # Published: maximum SEACM 187.42 rad/s^2 at about (-139, -170) deg; the robot is
    # mirror-symmetric, f(q) = f(-q), so (139, 170) is the same maximum (docs/reproduction.md).
    assert round(float(ds.seacm.max()), 2) == 187.42
    assert _argmax_deg(ds.seacm) in {(-139, -170), (139, 170)}


def test_published_mcs_maximum() -> None:
    ds = planar_grid()
    # Published: maximum MCS 7.69 rad/s at about (0, 180) deg with the box neighbourhood
    # (Section 5.2, Fig. 10; docs/reproduction.md). -180 and +180 are one pose on the grid.
    assert round(float(ds.mcs.max()), 2) == 7.69
    assert _argmax_deg(ds.mcs) in {(0, 180), (0, -180)}


def test_grid_is_mirror_symmetric() -> None:
    """f(q) = f(-q) (docs/reproduction.md): grid index k holds -pi + k step, so -q is index
    (-k) mod 360 on each axis."""
    ds = planar_grid()
    mirror = (-np.arange(360)) % 360
    for name in ("seacm", "kappa", "mcs"):
        v = ds[name].values
        np.testing.assert_allclose(v[np.ix_(mirror, mirror)], v, rtol=1e-9, atol=1e-9)
    for name in ("sw", "pcw", "wcw"):
        v = ds[name].values
        np.testing.assert_array_equal(v[np.ix_(mirror, mirror)], v, err_msg=name)


# --------------------------------------------------------------------------------------
# SEACM, ACM and capacity margin against the convex-hull oracle
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_seacm_equals_hull_oracle(name: str) -> None:
    robot = ROBOTS[name]
    q = random_q(robot, np.random.default_rng(1), 6)
    got = metrics.seacm(robot, q)
    signs = set()
    for k in range(len(q)):
        gens, lo, hi, centre, _ = accel_set(robot, q[k])
        want = hull_signed_distance(gens, lo, hi, centre, np.zeros((1, robot.dof)))[0]
        # eq. (9): the signed distance of a = 0 to the facets of A_a(q, 0).
        assert got[k] == pytest.approx(want, rel=0, abs=1e-9 * extent(gens, hi))
        signs.add(bool(want > 0))
    assert signs == {True, False}, "need poses inside and outside the static workspace"


def test_acm_equals_hull_oracle() -> None:
    """ACM (eq. 8) for a single desired vertex: its signed distance to the facets of
    A_a(q, qdot), whose centre moves with the Coriolis term -M^-1 C(q, qdot). The ACM tests
    use the planar robot only: the ACM kernel is a compilation of its own (~3 s spatial),
    and C itself is checked against pinocchio for both robots in test_dynamics."""
    robot = PLANAR
    rng = np.random.default_rng(2)
    q = random_q(robot, rng, 4)
    qdot = rng.normal(scale=2.0, size=q.shape)
    vertex = rng.normal(scale=5.0, size=robot.dof)
    got = metrics.acm(robot, q, qdot, vertex)
    for k in range(len(q)):
        gens, lo, hi, centre, _ = accel_set(robot, q[k], qdot[k])
        want = hull_signed_distance(gens, lo, hi, centre, vertex[None, :])[0]
        assert got[k] == pytest.approx(want, rel=0, abs=1e-9 * extent(gens, hi))


def test_acm_of_vertex_set_is_min_over_vertices() -> None:
    """eq. (8): the min over the vertices of A_d; against the hull oracle and against one
    call per vertex. Planar only: each number of vertices is a compilation of its own."""
    rng = np.random.default_rng(12)
    q = random_q(PLANAR, rng, 4)
    qdot = rng.normal(scale=2.0, size=q.shape)
    verts = rng.normal(scale=20.0, size=(3, 2))
    got = metrics.acm(PLANAR, q, qdot, verts)
    each = np.stack([metrics.acm(PLANAR, q, qdot, v) for v in verts], axis=-1)
    np.testing.assert_allclose(got, each.min(axis=-1), rtol=1e-12)
    for k in range(len(q)):
        gens, lo, hi, centre, _ = accel_set(PLANAR, q[k], qdot[k])
        want = hull_signed_distance(gens, lo, hi, centre, verts).min()
        assert got[k] == pytest.approx(want, rel=0, abs=1e-9 * extent(gens, hi))


def test_acm_at_rest_is_seacm_and_eq12_holds() -> None:
    robot = PLANAR
    rng = np.random.default_rng(3)
    q = random_q(robot, rng, 6)
    seacm = metrics.seacm(robot, q)
    kappa = metrics.kappa(robot, q)
    # eq. (9): the SEACM is the ACM at qdot = 0 with A_d = {0}.
    np.testing.assert_allclose(metrics.acm(robot, q, np.zeros_like(q)), seacm, rtol=1e-12)
    np.testing.assert_allclose(metrics.acm(robot, q, 0.0, np.zeros(robot.dof)), seacm, rtol=1e-12)
    for scale in (0.5, 3.0):
        qdot = rng.normal(scale=scale, size=q.shape)
        rho = metrics.acm(robot, q, qdot)
        # eq. (12): rho(q, qdot) >= SEACM(q) - kappa(q) ||qdot||^2.
        bound = seacm - kappa * np.sum(qdot**2, axis=-1)
        assert np.all(rho >= bound - 1e-9 * np.abs(seacm).max())


def test_external_wrench_contraction_bounds() -> None:
    """Footnote b: shrinking A_a by M^-1 B(w) lowers the SEACM by between w sigma_min(M^-1)
    and w sigma_max(M^-1) (the support of M^-1 B(w) along a unit normal n is w ||M^-1 n||).
    Planar only: every w_ext is a compilation of its own."""
    robot = PLANAR
    q = random_q(robot, np.random.default_rng(4), 6)
    w = 2.0
    drop = metrics.seacm(robot, q) - metrics.seacm(robot, q, w_ext=w)
    m_inv = np.linalg.inv(cablecap.dynamics(robot, q).M)
    sig = np.linalg.svd(m_inv, compute_uv=False)
    tol = 1e-9 * w * sig.max()
    assert np.all(drop >= w * sig.min(axis=-1) - tol)
    assert np.all(drop <= w * sig.max(axis=-1) + tol)
    assert np.all(drop > 0)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_capacity_margin_hull_oracle_and_static_equilibrium_duality(name: str) -> None:
    """With W_d = {G(q)} the capacity margin (eq. 5) of W_a = {-L^T f} (eq. 3) is >= 0 iff
    the robot can hold q at rest, i.e. iff SEACM >= 0 (eq. 18)."""
    robot = ROBOTS[name]
    q = random_q(robot, np.random.default_rng(5), 8)
    dyn = cablecap.dynamics(robot, q)
    margin = metrics.capacity_margin(robot, q, dyn.G[:, None, :])
    seacm = metrics.seacm(robot, q)
    held = metrics.static_equilibrium(robot, q)
    for k in range(len(q)):
        gens = -dyn.L[k].T
        want = hull_signed_distance(gens, robot.f_min, robot.f_max, 0 * dyn.G[k], dyn.G[k][None])
        assert margin[k] == pytest.approx(want[0], rel=0, abs=1e-9 * extent(gens, robot.f_max))
    assert np.all(np.abs(seacm) > 1e-6), "a pose on the boundary would make signs ambiguous"
    np.testing.assert_array_equal(np.sign(margin), np.sign(seacm))
    np.testing.assert_array_equal(held, seacm >= 0)
    assert held.any() and not held.all(), "need poses on both sides of the static workspace"


def positive_span_margin(lt: np.ndarray) -> float:
    """max t s.t. L^T f = 0, f_i >= t, sum f <= 1 (f, t free otherwise): > 0 iff some
    strictly positive f balances the columns of -L^T. With rank d this is positive spanning."""
    d, m = lt.shape
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    a_ub = np.vstack(
        [np.hstack([-np.eye(m), np.ones((m, 1))]), np.hstack([np.ones((1, m)), [[0.0]]])]
    )
    b_ub = np.concatenate([np.zeros(m), [1.0]])
    a_eq = np.hstack([lt, np.zeros((d, 1))])
    bounds = [(None, None)] * (m + 1)
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=np.zeros(d), bounds=bounds)
    assert res.status == 0, res.message
    return float(-res.fun)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_wrench_closure_matches_linear_program(name: str) -> None:
    robot = ROBOTS[name]
    q = random_q(robot, np.random.default_rng(6), 8)
    got = metrics.wrench_closure(robot, q)
    assert got.dtype == bool and got.shape == (8,)
    dyn = cablecap.dynamics(robot, q)
    want = []
    for k in range(len(q)):
        lt = dyn.L[k].T
        t = positive_span_margin(lt)
        assert t > 1e-6 or t < 1e-12, "too close to the WCW boundary to decide"
        want.append(t > 1e-6 and np.linalg.matrix_rank(lt) == robot.dof)
    np.testing.assert_array_equal(got, want)
    assert any(want) and not all(want), "need poses inside and outside the WCW"


# --------------------------------------------------------------------------------------
# kappa (eq. 22)
# --------------------------------------------------------------------------------------


def p_matrices(dyn: cablecap.Dynamics) -> np.ndarray:
    """P_i = sum_j (M^-1)_ij N_j (eq. 10), shape (..., d, d, d)."""
    return np.einsum("...ij,...jab->...iab", np.linalg.inv(dyn.M), dyn.N)


_PLANAR_Q = arrays(float, 2, elements=st.floats(-math.pi, math.pi))
_SPATIAL_Q = st.tuples(
    arrays(float, 3, elements=st.floats(0.2, 0.8)),
    arrays(float, 3, elements=st.floats(-1.2, 1.2)),
).map(np.concatenate)


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    which=st.sampled_from(["planar", "spatial"]),
    q_planar=_PLANAR_Q,
    q_spatial=_SPATIAL_Q,
    qdot=arrays(float, 6, elements=st.floats(-10.0, 10.0)),
)
def test_kappa_bounds_coriolis(which, q_planar, q_spatial, qdot) -> None:
    """eq. (11): ||M^-1 C(q, qdot)|| <= kappa(q) ||qdot||^2."""
    robot = ROBOTS[which]
    q = q_planar if which == "planar" else q_spatial
    qd = qdot[: robot.dof]
    dyn = cablecap.dynamics(robot, q)
    lhs = np.linalg.norm(np.linalg.solve(dyn.M, dyn.coriolis(qd)))
    kappa = float(metrics.kappa(robot, q))
    speed2 = float(qd @ qd)
    assert lhs <= kappa * speed2 * (1 + 1e-9) + 1e-12 * speed2


@pytest.mark.parametrize("name", list(ROBOTS))
def test_kappa_formula_and_tightness(name: str) -> None:
    """kappa = sqrt(sum_i ||P_i||_2^2) recomputed with numpy from M and N; and it is not
    loose: max over unit qdot of ||M^-1 C|| >= max_i ||P_i||_2 >= kappa / sqrt(d) (attained
    at an eigenvector of the P_i), and random directions reach >= 0.3 kappa (sanity)."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(7)
    q = random_q(robot, rng, 4)
    kappa = metrics.kappa(robot, q)
    dyn = cablecap.dynamics(robot, q)
    p = p_matrices(dyn)
    want = np.sqrt(np.sum(np.linalg.norm(p, ord=2, axis=(-2, -1)) ** 2, axis=-1))
    np.testing.assert_allclose(kappa, want, rtol=1e-10)
    d = robot.dof
    for k in range(len(q)):
        dirs = rng.normal(size=(4000, d))
        eig = np.concatenate([np.linalg.eigh(p[k, i])[1].T for i in range(d)])
        dirs = np.concatenate([dirs, eig])
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        ratio = np.linalg.norm(np.einsum("na,iab,nb->ni", dirs, p[k], dirs), axis=1)
        assert ratio.max() <= kappa[k] * (1 + 1e-9)
        assert ratio.max() >= kappa[k] / math.sqrt(d) * (1 - 1e-9)
        assert ratio[:4000].max() >= 0.3 * kappa[k]


def test_speed_bound_and_capability_radius() -> None:
    q = random_q(PLANAR, np.random.default_rng(8), 6)
    seacm, kappa = metrics.seacm(PLANAR, q), metrics.kappa(PLANAR, q)
    # eq. (14): sqrt(SEACM / kappa), zero outside the PCW.
    want = np.sqrt(np.maximum(seacm, 0.0) / kappa)
    np.testing.assert_allclose(metrics.speed_bound(PLANAR, q), want, rtol=1e-12)
    # eq. (15): the capability hypersphere's radius.
    np.testing.assert_array_equal(metrics.capability_radius(seacm), np.where(seacm > 0, seacm, 0))


# --------------------------------------------------------------------------------------
# Batching, degenerate poses, bad input
# --------------------------------------------------------------------------------------


#: Cable 1 of the spatial robot runs from (0, 0, 1) to the platform point (-0.15, -0.1, 0.05):
#: at this pose it has zero length, so the pose has no defined cable direction.
ZERO_LENGTH_POSE = (0.15, 0.1, 0.95, 0.0, 0.0, 0.0)


def batch_of_eight(robot: cablecap.Robot) -> np.ndarray:
    """Eight poses; for the spatial robot pose 2 has a zero-length cable."""
    q = random_q(robot, np.random.default_rng(9), 8)
    if robot is SPATIAL:
        q[2] = ZERO_LENGTH_POSE
    return q


@pytest.mark.parametrize("name", list(ROBOTS))
def test_batched_equals_loop_of_single_calls(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    # evaluate only: metrics.seacm / metrics.kappa are evaluate with one name, and each
    # metric set is a program of its own (two more compiles per batch size, checking the
    # same batching).
    robot = ROBOTS[name]
    q = batch_of_eight(robot)
    single = {}
    names = ("seacm", "kappa", "speed_bound", "sw", "pcw", "wcw")
    each = [metrics.evaluate(robot, x, names) for x in q]
    for n in names:
        assert each[0][n].shape == ()
        single[f"evaluate {n}"] = np.array([e[n] for e in each])
    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 8)  # the whole batch in one compiled call
    for shape in ((8,), (2, 4)):
        qb = q.reshape((*shape, robot.dof))
        got = {f"evaluate {k}": v for k, v in metrics.evaluate(robot, qb, names).items()}
        for key, v in got.items():
            assert v.shape == shape, key
            # NaN (the zero-length pose) must match NaN: assert_allclose's equal_nan.
            np.testing.assert_allclose(v.reshape(-1), single[key], rtol=1e-12, err_msg=key)


def test_zero_length_cable_gives_nan_for_that_pose_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 8)  # the bad pose shares a compiled call
    q = batch_of_eight(SPATIAL)
    out = metrics.evaluate(SPATIAL, q, ("seacm", "sw", "wcw", "kappa"))
    good = np.arange(8) != 2
    for key in ("seacm", "sw", "wcw"):
        assert np.isnan(out[key][2]), key
        assert np.all(np.isfinite(out[key][good])), key
    assert np.all(np.isfinite(out["kappa"]))  # the inertia is defined everywhere
    seacm = metrics.seacm(SPATIAL, q)
    assert np.isnan(seacm[2]) and np.all(np.isfinite(seacm[good]))
    assert not metrics.wrench_closure(SPATIAL, q)[2]
    assert not metrics.static_equilibrium(SPATIAL, q)[2]


@pytest.mark.parametrize("name", list(ROBOTS))
def test_wrong_trailing_size_names_d(name: str) -> None:
    robot = ROBOTS[name]
    d = robot.dof
    calls = (
        lambda q: metrics.seacm(robot, q),
        lambda q: metrics.kappa(robot, q),
        lambda q: metrics.evaluate(robot, q),
        lambda q: metrics.acm(robot, q, np.zeros(q.shape)),
        lambda q: metrics.capacity_margin(robot, q, np.zeros(d)),
    )
    for call in calls:
        for shape in ((d + 1,), (3, d - 1)):
            with pytest.raises(cablecap.InputError, match=f"d = {d}"):
                call(np.zeros(shape))


def test_bad_input_raises_input_error() -> None:
    q = np.zeros(2)
    with pytest.raises(cablecap.InputError, match="unknown metric"):
        metrics.evaluate(PLANAR, q, ("seacm", "volume"))
    with pytest.raises(cablecap.InputError, match="desired"):
        metrics.acm(PLANAR, q, q, np.zeros((2, 3)))
    with pytest.raises(cablecap.InputError, match="desired"):
        metrics.acm(PLANAR, q, q, np.zeros(3))
    with pytest.raises(cablecap.InputError, match="desired_wrenches"):
        metrics.capacity_margin(PLANAR, q, np.zeros((4, 1)))
    with pytest.raises(cablecap.InputError, match="not finite"):
        metrics.acm(PLANAR, q, q, [[np.nan, 0.0]])
    with pytest.raises(cablecap.InputError, match="not finite"):
        metrics.seacm(PLANAR, [0.0, np.inf])
    with pytest.raises(cablecap.InputError, match="qdot: not finite"):
        metrics.acm(PLANAR, q, [np.nan, 0.0])


def test_acm_qdot_of_wrong_shape_raises_input_error() -> None:
    with pytest.raises(cablecap.InputError, match="qdot"):
        metrics.acm(PLANAR, np.zeros(2), np.zeros(3))
