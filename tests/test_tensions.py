"""cablecap.tensions: cable forces within their bounds that realise a motion.

Feasible motions are drawn the other way round: forces uniformly within the pose's bounds,
then the acceleration they give by forward dynamics (eq. 1), so the wrench to reproduce is
known independently. The QP and the LP are checked against independent solvers (DAQP, a
dual active-set QP solver, and HiGHS' simplex, both called here per pose), infeasibility
against cablecap's capacity margin (eq. 5), the closed forms against a per-pose reading of
Pott's algorithms, and their compiled kernel against the numpy route it replaces
(including near-singular poses, which it hands back to that route).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from pathlib import Path

import daqp
import highspy
import jax
import numpy as np
import pytest

import cablecap
from cablecap._batch import batched
from cablecap._errors import InputError
from cablecap.tension_distribution import _api, _compiled, _numpy

PLANAR = cablecap.robots.paper_planar()
SPATIAL = cablecap.robots.paper_spatial()
ROBOTS = {"planar": PLANAR, "spatial": SPATIAL}
METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")
EXACT = ("min_norm", "min_sum")
N = 10_000


@dataclasses.dataclass(frozen=True)
class Motion:
    """Random motions with what the cables must produce: A = -L^T (n, d, m), w (n, d)."""

    q: np.ndarray
    qdot: np.ndarray
    qddot: np.ndarray
    a: np.ndarray
    w: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def draw(robot: cablecap.Robot, n: int, seed: int, spread: float | None = None) -> Motion:
    """n motions driven by forces drawn uniformly within the bounds (``spread=None``) or,
    per pose, within the bounds' box about its centre scaled by U(0, spread) (many outside)."""
    rng = np.random.default_rng(seed)
    if robot.dof == 2:
        q = rng.uniform(-np.pi, np.pi, (n, 2))
        qdot = rng.normal(0.0, 2.0, (n, 2))
    else:  # inside the frame, tilted up to 0.3 rad
        q = np.concatenate([rng.uniform(0.2, 0.8, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))], 1)
        qdot = rng.normal(0.0, 0.5, (n, 6))
    dyn = cablecap.dynamics(robot, q)
    scale = 1.0 if spread is None else rng.uniform(0.0, spread, (n, 1))
    mid, half = 0.5 * (dyn.f_min + dyn.f_max), 0.5 * (dyn.f_max - dyn.f_min)
    f = mid + scale * rng.uniform(-1.0, 1.0, (n, robot.n_cables)) * half
    a = -np.swapaxes(dyn.L, -1, -2)
    w = np.einsum("ndm,nm->nd", a, f)
    # eq. (1) solved for the acceleration: M qdd = -L^T f - C - G
    qddot = np.linalg.solve(dyn.M, (w - dyn.coriolis(qdot) - dyn.G)[..., None])[..., 0]
    return Motion(q, qdot, qddot, a, w, dyn.f_min, dyn.f_max)


@pytest.fixture(scope="module", params=list(ROBOTS))
def solved(request: pytest.FixtureRequest) -> tuple[cablecap.Robot, Motion, dict]:
    robot = ROBOTS[request.param]
    mo = draw(robot, N, seed=11)
    got = {m: cablecap.tensions(robot, mo.q, mo.qdot, mo.qddot, method=m) for m in METHODS}
    return robot, mo, got


def wrench_error(mo: Motion, f: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """||A f - w|| / ||w|| at the poses ``ok``, for their forces f."""
    miss = np.einsum("ndm,nm->nd", mo.a[ok], f) - mo.w[ok]
    return np.linalg.norm(miss, axis=-1) / np.linalg.norm(mo.w[ok], axis=-1)


@pytest.mark.parametrize("method", METHODS)
def test_forces_reproduce_the_wrench_within_their_bounds(solved, method: str) -> None:
    """On 10,000 random feasible motions every method's forces produce the wrench of eq. (1)
    to 1e-9 relative and respect the bounds exactly; the exact methods find forces at every
    pose, the closed forms where they report success (and NaN elsewhere)."""
    robot, mo, got = solved
    r = got[method]
    assert r.forces.shape == (N, robot.n_cables) and r.feasible.shape == (N,)
    np.testing.assert_allclose(r.wrench, mo.w, rtol=0, atol=1e-9 * np.abs(mo.w).max())
    if method in EXACT:
        assert r.feasible.all()
    ok = r.feasible
    assert ok.sum() > N // 2  # not vacuous: the closed forms too solve most interior points
    f = r.forces[ok]
    assert np.all(f >= mo.lo[ok]) and np.all(f <= mo.hi[ok])
    assert wrench_error(mo, f, ok).max() < 1e-9
    np.testing.assert_allclose(
        r.residual[ok], wrench_error(mo, f, ok) * np.linalg.norm(mo.w[ok], axis=-1), atol=1e-9
    )
    assert np.isnan(r.forces[~ok]).all() and np.isnan(r.residual[~ok]).all()


def _daqp_min_norm(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """min ||f||^2 s.t. a f = w, lo <= f <= hi by DAQP: the first m constraints are the
    simple bounds, then the d rows of a as equalities (sense 5: active and immutable)."""
    d, m = a.shape
    sense = np.concatenate([np.zeros(m, np.int32), np.full(d, 5, np.int32)])
    x, _, flag, _ = daqp.solve(
        np.eye(m), np.zeros(m), a.copy(), np.concatenate([hi, w]), np.concatenate([lo, w]), sense
    )
    assert flag == 1, f"DAQP exit flag {flag}"
    return x


def _highs() -> highspy.Highs:
    """A quiet HiGHS; no presolve (2-3x faster on these 7-column LPs, the same simplex)."""
    solver = highspy.Highs()
    solver.setOptionValue("output_flag", False)
    solver.setOptionValue("presolve", "off")
    return solver


def _highs_min_sum(solver: highspy.Highs, a, w, lo, hi) -> float | None:
    """min sum f s.t. a f = w, lo <= f <= hi by HiGHS' simplex: its optimal objective, or
    None where HiGHS proves the LP infeasible."""
    d, m = a.shape
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = m, d
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = np.ones(m), lo, hi
    lp.row_lower_, lp.row_upper_ = w, w
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.arange(0, d * m + 1, d)
    lp.a_matrix_.index_ = np.tile(np.arange(d), m)
    lp.a_matrix_.value_ = a.T.ravel()
    solver.passModel(lp)
    solver.run()
    status = solver.getModelStatus()
    if status == highspy.HighsModelStatus.kInfeasible:
        return None
    assert status == highspy.HighsModelStatus.kOptimal, solver.modelStatusToString(status)
    return solver.getInfo().objective_function_value


def test_qp_and_lp_equal_independent_solvers(solved) -> None:
    """min_norm's forces equal DAQP's QP optimum and min_sum's total force HiGHS' LP
    optimum, to 1e-7 relative, at all 10,000 poses (the LP's optimum may be a whole face,
    so its objective is compared, not its forces)."""
    _, mo, got = solved
    solver = _highs()
    qp_err = lp_err = 0.0
    for k in range(N):
        x = _daqp_min_norm(mo.a[k], mo.w[k], mo.lo[k], mo.hi[k])
        qp_err = max(qp_err, np.abs(got["min_norm"].forces[k] - x).max() / np.abs(x).max())
        best = _highs_min_sum(solver, mo.a[k], mo.w[k], mo.lo[k], mo.hi[k])
        assert best is not None, f"HiGHS: pose {k} infeasible"
        lp_err = max(lp_err, abs(got["min_sum"].forces[k].sum() - best) / abs(best))
    assert qp_err < 1e-7
    assert lp_err < 1e-7


def _pott_2014(a, w, lo, hi) -> np.ndarray | None:
    """One pose of Pott's improved closed form, read from the paper: remove the most
    violated cable at its bound, re-solve the closed form for the rest (None: failed)."""
    d, m = a.shape
    free = list(range(m))
    f = 0.5 * (lo + hi)
    tol = 1e-9 * max(np.abs(lo).max(), np.abs(hi).max())
    while True:
        mid = 0.5 * (lo + hi)[free]
        rhs = w - a @ f + a[:, free] @ f[free]  # the free cables' share of the wrench
        step = np.linalg.lstsq(a[:, free], rhs - a[:, free] @ mid, rcond=None)[0]
        f[free] = mid + step
        over, under = f - hi, lo - f
        if max(over.max(), under.max()) <= tol:
            return f
        i = int(np.argmax(over)) if over.max() > under.max() else int(np.argmax(under))
        f[i] = hi[i] if over.max() > under.max() else lo[i]
        free.remove(i)
        if len(free) < d:
            return None


def test_closed_forms_follow_pott(solved) -> None:
    """The closed form is the point of the wrench equation nearest the mid-range forces
    (Pott 2009: checked by its normal equations, f - f_m in the row space of A); the
    improved closed form equals a per-pose reading of Pott 2014 on 300 poses, agrees with
    the closed form wherever that succeeds and succeeds at least as often."""
    _, mo, got = solved
    cf, icf = got["closed_form"], got["improved_closed_form"]
    ok = cf.feasible
    gap = cf.forces[ok] - 0.5 * (mo.lo[ok] + mo.hi[ok])
    # gap in range(A^T): its least-squares fit by the columns of A^T leaves nothing
    rows = np.flatnonzero(ok)[:300]
    fit = np.array(
        [np.linalg.lstsq(mo.a[k].T, g, rcond=None)[0] for k, g in zip(rows, gap[:300], strict=True)]
    )
    back = np.einsum("ndm,nd->nm", mo.a[rows], fit)
    np.testing.assert_allclose(back, gap[:300], rtol=0, atol=1e-9 * mo.hi.max())
    assert np.all(icf.feasible[ok])
    np.testing.assert_allclose(icf.forces[ok], cf.forces[ok], rtol=0, atol=1e-9 * mo.hi.max())
    for k in range(300):
        want = _pott_2014(mo.a[k], mo.w[k], mo.lo[k], mo.hi[k])
        if want is None:
            assert not icf.feasible[k]
        else:
            assert icf.feasible[k]
            np.testing.assert_allclose(icf.forces[k], want, rtol=0, atol=1e-8 * mo.hi.max())


@pytest.mark.parametrize("name", list(ROBOTS))
def test_points_outside_the_wrench_set_are_all_flagged(name: str) -> None:
    """10,000 motions driven by forces up to three times the bounds' half-range off their
    centre: where cablecap's capacity margin (eq. 5) says the wrench is outside W_a, every
    method flags the pose (NaN forces); where it is inside, min_norm and min_sum find
    forces. Poses within rounding of the boundary decide neither way and are left out."""
    robot = ROBOTS[name]
    mo = draw(robot, N, seed=12, spread=3.0)
    margin = cablecap.capacity_margin(robot, mo.q, mo.w[:, None, :])
    reach = np.linalg.norm(mo.a, axis=1).max(-1) * mo.hi.max(-1)
    band = 1e-9 * (np.linalg.norm(mo.w, axis=-1) + reach)
    outside, inside = margin < -band, margin > band
    assert outside.sum() > N // 4 and inside.sum() > N // 10
    for method in METHODS:
        r = cablecap.tensions(robot, mo.q, mo.qdot, mo.qddot, method=method)
        assert not r.feasible[outside].any(), method
        assert np.isnan(r.forces[outside]).all()
        if method in EXACT:
            assert r.feasible[inside].all(), method


def test_batch_axes_and_external_wrench(solved) -> None:
    """Leading axes are kept; an external wrench (eq. 1: M qdd + C + G + w_ext = -L^T f)
    asks the cables for the same forces as the acceleration that needs the same wrench.
    (2,048 poses: the size the 10,000 already compiled.)"""
    robot, mo, got = solved
    d, m, n = robot.dof, robot.n_cables, 2048
    q, qd, qdd = mo.q[:n], mo.qdot[:n], mo.qddot[:n]
    r = cablecap.tensions(
        robot, q.reshape(2, n // 2, d), qd.reshape(2, n // 2, d), qdd.reshape(2, n // 2, d)
    )
    assert r.forces.shape == (2, n // 2, m) and r.feasible.shape == r.residual.shape == (2, n // 2)
    np.testing.assert_allclose(r.forces.reshape(n, m), got["min_norm"].forces[:n], rtol=1e-12)
    ext = np.random.default_rng(3).normal(0.0, 0.5, (n, d))
    dyn = cablecap.dynamics(robot, q)
    shifted = qdd - np.linalg.solve(dyn.M, ext[..., None])[..., 0]
    for method in METHODS:
        with_ext = cablecap.tensions(robot, q, qd, shifted, method=method, w_ext=ext)
        np.testing.assert_allclose(with_ext.wrench, mo.w[:n], rtol=0, atol=1e-9 * mo.hi.max())
        np.testing.assert_array_equal(with_ext.feasible, got[method].feasible[:n])
        np.testing.assert_allclose(
            with_ext.forces, got[method].forces[:n], rtol=0, atol=1e-8 * mo.hi.max()
        )


def test_pose_dependent_bounds_are_respected() -> None:
    """With the robot's force_bounds function (20 N up to a ceiling growing with q2), the
    forces stay within the pose's own bounds, and min_norm equals DAQP under them."""
    import jax.numpy as jnp

    def bounds(q):
        return jnp.full(4, 20.0), jnp.full(4, 140.0 + 100.0 * jnp.cos(q[1]))

    robot = dataclasses.replace(PLANAR, force_bounds=bounds)
    mo = draw(robot, 64, seed=5)
    ceiling = 140.0 + 100.0 * np.cos(mo.q[:, 1])
    np.testing.assert_allclose(mo.hi, np.repeat(ceiling[:, None], 4, axis=1))
    for method in METHODS:
        r = cablecap.tensions(robot, mo.q, mo.qdot, mo.qddot, method=method)
        ok = r.feasible
        assert np.all(r.forces[ok] >= 20.0) and np.all(r.forces[ok] <= ceiling[ok, None])
        assert wrench_error(mo, r.forces[ok], ok).max() < 1e-9
    r = cablecap.tensions(robot, mo.q, mo.qdot, mo.qddot)
    assert r.feasible.all()
    want = np.array([_daqp_min_norm(mo.a[k], mo.w[k], mo.lo[k], mo.hi[k]) for k in range(64)])
    np.testing.assert_allclose(r.forces, want, rtol=0, atol=1e-7 * ceiling.max())


def test_zero_length_cable_gives_a_flagged_pose_not_an_exception(solved) -> None:
    """Cable 5 of the spatial robot runs from (0.5, 0, 0) to the platform point (0, -0.1,
    -0.05): at q = (0.5, 0.1, 0.05, 0, 0, 0) it has zero length and no direction; that pose
    alone is flagged, the batch goes on."""
    robot, mo, got = solved
    if robot is not SPATIAL:
        pytest.skip("a spatial-robot geometry")
    n = 2048  # the size the 10,000 already compiled
    q, qdot, qddot = mo.q[:n].copy(), mo.qdot[:n].copy(), mo.qddot[:n].copy()
    q[0], qdot[0], qddot[0] = [0.5, 0.1, 0.05, 0.0, 0.0, 0.0], 0.0, 0.0
    for method in METHODS:
        r = cablecap.tensions(robot, q, qdot, qddot, method=method)
        assert not r.feasible[0] and np.isnan(r.forces[0]).all()
        np.testing.assert_array_equal(r.feasible[1:], got[method].feasible[1:n])


def test_past_the_enumeration_limit_highs_solves_each_pose(
    solved, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Past MAX_CANDIDATES faces per pose, HiGHS solves each pose (the LP through scipy,
    the QP through highspy): the same optima as the enumeration."""
    robot, mo, got = solved
    monkeypatch.setattr(_numpy, "MAX_CANDIDATES", 4)
    k = slice(0, 40)
    args = (mo.a[k], mo.w[k], mo.lo[k], mo.hi[k])
    lp = _numpy.SOLVERS["min_sum"](*args)
    np.testing.assert_allclose(lp.sum(-1), got["min_sum"].forces[k].sum(-1), rtol=1e-9)
    qp = _numpy.SOLVERS["min_norm"](*args)
    np.testing.assert_allclose(qp, got["min_norm"].forces[k], rtol=0, atol=1e-7 * mo.hi.max())


@pytest.mark.parametrize(
    ("kwargs", "culprit"),
    [
        ({"q": np.zeros((3, 3))}, "q"),
        ({"qdot": [np.nan, 0.0]}, "qdot"),
        ({"qddot": np.zeros((2, 3))}, "qddot"),
        ({"qddot": np.zeros((4, 2))}, "qddot"),
        ({"w_ext": np.zeros(3)}, "w_ext"),
        ({"method": "min-norm"}, "did you mean 'min_norm'"),
    ],
)
def test_bad_input_names_the_argument(kwargs: dict, culprit: str) -> None:
    args = {"q": np.zeros((3, 2)), "qdot": np.zeros(2), "qddot": np.zeros((3, 2))} | kwargs
    with pytest.raises(InputError, match=culprit):
        cablecap.tensions(PLANAR, **args)


def test_rank_deficient_jacobian_is_solved_exactly() -> None:
    """A pose whose A = -L^T has rank 1 < d (its two rows parallel) beside a generic one:
    QR cannot tell the rank, so that pose takes the SVD; its QP and LP optima equal DAQP's
    and HiGHS' on the one independent row, and a wrench off A's range is infeasible."""
    row = np.array([1.0, 2.0, -1.0, 0.5])
    a = np.stack([np.stack([row, 2.0 * row]), [[1.0, -1.0, 0.3, 0.2], [0.1, 0.4, -1.0, 0.9]]])
    lo, hi = np.zeros((2, 4)), np.full((2, 4), 250.0)
    w = np.einsum("ndm,nm->nd", a, np.full((2, 4), 100.0))
    solver = _highs()
    for k, rows in ((0, slice(0, 1)), (1, slice(0, 2))):
        want_qp = _daqp_min_norm(a[k, rows], w[k, rows], lo[k], hi[k])
        want_lp = _highs_min_sum(solver, a[k, rows], w[k, rows], lo[k], hi[k])
        assert want_lp is not None
        for method, check in (("min_norm", want_qp), ("min_sum", want_lp)):
            f, ok, _ = _numpy.accept(a, w, lo, hi, _numpy.SOLVERS[method](a, w, lo, hi))
            assert ok.all()
            got = f[k] if method == "min_norm" else f[k].sum()
            np.testing.assert_allclose(got, check, rtol=1e-9, atol=1e-9)
    off = w + np.array([[0.0, 1.0], [0.0, 0.0]])  # no longer in the range of the first A
    for method in METHODS:
        _, ok, _ = _numpy.accept(a, off, lo, hi, _numpy.SOLVERS[method](a, off, lo, hi))
        assert ok.tolist() == [False, True], method


def test_wrenches_on_the_boundary_of_the_set_are_feasible(solved) -> None:
    """Wrenches on a facet of W_a (d - 1 cables anywhere in range, every other cable at the
    bound the facet's outward normal picks): the exact methods still find forces, which
    produce them to 1e-9 and stay within bounds; the capacity margin there is 0."""
    robot, mo, _ = solved
    n, d, m = 2048, robot.dof, robot.n_cables  # the size the 10,000 already compiled
    rng = np.random.default_rng(21)
    a, lo, hi = mo.a[:n], mo.lo[:n], mo.hi[:n]
    span = np.argsort(rng.uniform(size=(n, m)), axis=-1)[:, : d - 1]  # the facet's generators
    cols = np.take_along_axis(a, span[:, None, :], axis=-1)  # (n, d, d - 1)
    normal = np.linalg.svd(np.swapaxes(cols, 1, 2))[2][:, -1]  # orthogonal to them
    side = np.einsum("nd,ndm->nm", normal, a)
    f = np.where(side > 0, hi, lo)
    inner = rng.uniform(lo, hi)
    np.put_along_axis(f, span, np.take_along_axis(inner, span, axis=-1), axis=-1)
    w = np.einsum("ndm,nm->nd", a, f)
    dyn = cablecap.dynamics(robot, mo.q[:n])
    qddot = np.linalg.solve(dyn.M, (w - dyn.coriolis(mo.qdot[:n]) - dyn.G)[..., None])[..., 0]
    margin = cablecap.capacity_margin(robot, mo.q[:n], w[:, None, :])
    assert np.abs(margin).max() < 1e-9 * np.abs(w).max()
    edge = dataclasses.replace(mo, q=mo.q[:n], a=a, w=w, lo=lo, hi=hi)
    for method in METHODS:
        r = cablecap.tensions(robot, mo.q[:n], mo.qdot[:n], qddot, method=method)
        if method in EXACT:
            assert r.feasible.all(), method
        ok = r.feasible
        assert np.all(r.forces[ok] >= lo[ok]) and np.all(r.forces[ok] <= hi[ok])
        assert wrench_error(edge, r.forces[ok], ok).max(initial=0.0) < 1e-9


def test_fewer_cables_than_coordinates() -> None:
    """m = 2 cables on d = 3 coordinates (no null space, A^+ through the SVD): a wrench in
    A's range has its one solution, f = (2, 3) for w = (2, 3, 5) with columns (1, 0, 1) and
    (0, 1, 1); one off the range, w = (2, 3, 6), has none, by every method."""
    a = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]] * 2)
    lo, hi = np.zeros((2, 2)), np.full((2, 2), 10.0)
    w = np.array([[2.0, 3.0, 5.0], [2.0, 3.0, 6.0]])
    for method in METHODS:
        f, ok, _ = _numpy.accept(a, w, lo, hi, _numpy.SOLVERS[method](a, w, lo, hi))
        assert ok.tolist() == [True, False], method
        np.testing.assert_allclose(f[0], [2.0, 3.0], rtol=1e-14)


@pytest.mark.parametrize(("d", "m"), [(3, 6), (2, 5), (4, 8)])
def test_more_redundancy_than_the_paper_robots(d: int, m: int) -> None:
    """Random A (d x m) with 3-4 redundant cables, so faces of 3 and 4 fixed forces (the
    LAPACK path) are enumerated too: min_norm equals DAQP and min_sum HiGHS to 1e-7 where
    the wrench is feasible, and both flag exactly the wrenches HiGHS finds infeasible."""
    rng = np.random.default_rng(d * 100 + m)
    n = 300
    a = rng.normal(size=(n, d, m))
    lo = rng.uniform(0.0, 5.0, (n, m))
    hi = lo + rng.uniform(1.0, 100.0, (n, m))
    scale = rng.uniform(0.0, 2.0, (n, 1))  # forces up to twice the half-range off centre
    w = np.einsum(
        "ndm,nm->nd", a, 0.5 * (lo + hi) + scale * (rng.uniform(size=(n, m)) - 0.5) * (hi - lo)
    )
    qp, qp_ok, _ = _numpy.accept(a, w, lo, hi, _numpy.SOLVERS["min_norm"](a, w, lo, hi))
    lp, lp_ok, _ = _numpy.accept(a, w, lo, hi, _numpy.SOLVERS["min_sum"](a, w, lo, hi))
    solver = _highs()
    feasible = np.zeros(n, dtype=bool)
    for k in range(n):
        best = _highs_min_sum(solver, a[k], w[k], lo[k], hi[k])
        feasible[k] = best is not None
        if best is not None:
            assert abs(lp[k].sum() - best) <= 1e-7 * max(1.0, abs(best))
            x = _daqp_min_norm(a[k], w[k], lo[k], hi[k])
            np.testing.assert_allclose(qp[k], x, rtol=0, atol=1e-7 * np.abs(x).max())
    assert 0 < feasible.sum() < n  # both kinds drawn
    np.testing.assert_array_equal(qp_ok, feasible)
    np.testing.assert_array_equal(lp_ok, feasible)


# ---------------------------------------------------------------------------------------------
# The compiled kernels against the numpy route they replace
# ---------------------------------------------------------------------------------------------

#: The benchmark's 8-cable robots (IPAnema-like, fully constrained; CoGiRo-like, suspended).
_spec = importlib.util.spec_from_file_location(
    "bench_tensions", Path(__file__).resolve().parents[1] / "benchmarks" / "bench_tensions.py"
)
bench = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(bench)  # type: ignore[union-attr]
EIGHT = {"ipanema": bench.ipanema_like(), "cogiro": bench.cogiro_like()}


def numpy_path(
    robot: cablecap.Robot,
    q: np.ndarray,
    qdot: np.ndarray,
    qddot: np.ndarray,
    method: str,
    w_ext: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces, feasibility and residual of ``method`` by the numpy route (the batched
    problem, then the method's ``_SOLVERS`` entry and ``_accept``), which the compiled
    kernels replace and still use where they cannot trust their own factorization."""
    ext = np.zeros_like(q) if w_ext is None else w_ext
    joints = cablecap.tension_distribution.joint_columns(robot, split=method == "min_sum")
    with jax.enable_x64(True):
        x, ok, residual, _ = _api._solve_numpy(robot, q, qdot, qddot, ext, method, joints)
    return x, ok, residual


def assert_same_forces(r: cablecap.Tensions, want: tuple, scale: float) -> None:
    """The same poses feasible, their residuals within 1e-9 of ``scale``, and their forces
    too, or for the LP (whose optimum need not be unique) their sums."""
    x, ok, residual = want
    np.testing.assert_array_equal(r.feasible, ok)
    np.testing.assert_allclose(r.residual, residual, rtol=0, atol=1e-9 * scale)
    if r.method == "min_sum":
        np.testing.assert_allclose(r.forces.sum(-1), x.sum(-1), rtol=0, atol=1e-9 * scale)
        assert np.isnan(r.forces).tolist() == np.isnan(x).tolist()
    else:
        np.testing.assert_allclose(r.forces, x, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("method", METHODS)
def test_fused_kernels_equal_the_numpy_path(solved, method: str) -> None:
    """On the 10,000 random motions, every method computed in one compiled program
    (dynamics by projected Newton-Euler, normal equations, faces or closed forms,
    acceptance) finds forces at the same poses as the numpy route, equal to 1e-9 of the
    largest bound."""
    robot, mo, got = solved
    want = numpy_path(robot, mo.q, mo.qdot, mo.qddot, method)
    assert_same_forces(got[method], want, mo.hi.max())


@pytest.mark.parametrize("name", list(EIGHT))
def test_fused_kernels_on_eight_cables(name: str) -> None:
    """The benchmark's 8-cable robots (129 QP faces a pose), at motions driven by forces
    up to 1.5 times the half-range off centre (many outside the bounds, so the improved
    closed form's passes fix one and two cables): every method equals the numpy route to
    1e-9 of the largest bound."""
    robot = EIGHT[name]
    mo = draw(robot, 2048, seed=23, spread=1.5)
    for method in METHODS:
        r = cablecap.tensions(robot, mo.q, mo.qdot, mo.qddot, method=method)
        assert 0.2 < r.feasible.mean() < 0.95, method  # both kinds of pose
        assert_same_forces(r, numpy_path(robot, mo.q, mo.qdot, mo.qddot, method), mo.hi.max())


def test_near_singular_poses_are_solved_again_by_numpy() -> None:
    """Towards the Euler angles' gimbal lock (b = pi/2: the a and c axes align, A loses a
    rank) the normal equations lose cond(A)^2 eps: from some b on the compiled kernels no
    longer trust their factor and those poses are solved again by the QR (or, at the lock,
    the SVD) of the numpy route. Every pose of the sweep, on either side, equals the numpy
    route to 1e-9 of the largest bound (wrenches drawn in A's range: w_ext = A f - G)."""
    robot = EIGHT["ipanema"]
    gap = np.concatenate([np.logspace(-1, -9, 17), [0.0]])
    q = np.tile([0.1, -0.2, 1.0, 0.3, 0.0, -0.4], (len(gap), 1))
    q[:, 4] = np.pi / 2 - gap
    still = np.zeros_like(q)
    dyn = cablecap.dynamics(robot, q)
    f = np.random.default_rng(24).uniform(dyn.f_min, dyn.f_max)
    ext = np.einsum("nmd,nm->nd", -dyn.L, f) - dyn.G
    with jax.enable_x64(True):
        kernel = batched(
            robot, _compiled.closed_last, q, still, still, ext, static=("closed_form",)
        )
    trusted = kernel["exact"]
    assert trusted[0] and not trusted[-4:].any()  # both routes taken
    for method in METHODS:
        r = cablecap.tensions(robot, q, still, still, method=method, w_ext=ext)
        assert_same_forces(r, numpy_path(robot, q, still, still, method, ext), dyn.f_max.max())
        assert r.feasible.any(), method  # not vacuous
