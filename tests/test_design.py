"""cablecap.design: the parameter vector <-> robot mapping, the metrics' gradients against
central finite differences (and the engine's values), the soft-min surrogate at a facet
switch, and the design loop end to end through the CLI (planar robot, static workspace).

Compile time dominates here: every check of one robot shares one compiled program (a
design per pose, :func:`cablecap.design.metric`, so one reverse pass gives every pair's
gradient and the finite differences reuse the same shapes).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from typer.testing import CliRunner

import cablecap
from cablecap import design as dsn
from cablecap.cli import app

#: Pairs (design, pose) of the gradient checks, per robot (the issue's 200).
PAIRS = 200

#: Central differences of 4th order (f(x -+ 2h), f(x -+ h)): truncation ~h^4, so the
#: comparison measures the gradient, not the stencil (2nd order at h = 1e-5 was off by up
#: to 9e-5 relative on the spatial robot, whose SEACM curves strongly).
STEP = 1e-5


def _pairs(
    d: dsn.Design, low: np.ndarray, high: np.ndarray, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random designs inside the inner half of the design's box, poses in [low, high] and
    unit directions, PAIRS of each."""
    rng = np.random.default_rng(seed)
    lo, hi = d.bounds
    x = d.x0 + (rng.uniform(size=(PAIRS, d.size)) - 0.5) * (hi - lo) / 2
    q = rng.uniform(low, high, size=(PAIRS, d.robot.dof))
    u = rng.normal(size=(PAIRS, d.size))
    return x, q, u / np.linalg.norm(u, axis=1, keepdims=True)


#: The desired wrench set of the capacity-margin checks: a box of +-5 N m on each joint.
WRENCHES = cablecap.box([5.0, 5.0])


def _extra(name: str) -> dict[str, Any]:
    return {"desired_wrenches": WRENCHES} if name == "capacity_margin" else {}


@functools.cache
def _value_and_grad(d: dsn.Design, name: str) -> Callable[..., Any]:
    """Per pose, the metric and its gradient in that pose's own design: one program."""

    def total(x: jax.Array, q: jax.Array) -> tuple[jax.Array, jax.Array]:
        values = dsn.metric(d, x, q, name, **_extra(name))
        return values.sum(), values

    with jax.enable_x64(True):
        return jax.jit(jax.value_and_grad(total, has_aux=True))


@functools.cache
def _facets(d: dsn.Design, name: str = "seacm") -> Callable[..., Any]:
    with jax.enable_x64(True):
        return jax.jit(functools.partial(dsn.facets, d, name=name, **_extra(name)))


def _check_gradients(d: dsn.Design, name: str, x: np.ndarray, q: np.ndarray, u: np.ndarray) -> int:
    """Directional derivatives along ``u`` by autodiff and by 4th-order central differences
    agree to 1e-6 relative at every pair away from a facet switch; returns how many
    pairs were away from one."""
    fn = _value_and_grad(d, name)
    with jax.enable_x64(True):
        (_, value), grad = fn(x, q)

        def at(step: float) -> np.ndarray:
            return np.asarray(fn(x + step * u, q)[0][1])

        fd = (8 * (at(STEP) - at(-STEP)) - (at(2 * STEP) - at(-2 * STEP))) / (12 * STEP)
    ad = np.einsum("pn,pn->p", np.asarray(grad), u)
    value = np.asarray(value)
    away = np.ones(len(x), dtype=bool)  # kappa: the top eigenvalues are simple here
    if name != "kappa":
        with jax.enable_x64(True):
            facets, valid = _facets(d, name)(x, q)
        # Away from a switch: the runner-up facet (a different value: parallel generators
        # give the same facet twice) is 0.1 % of the value above the active one, far more
        # than the stencil moves it (4 h |grad| <= 4e-5 |grad|).
        slack = np.sort(np.where(np.asarray(valid), np.asarray(facets), np.inf), axis=1)
        distinct = np.where(slack - slack[:, :1] > 1e-12 * np.abs(slack[:, :1]), slack, np.inf)
        away = distinct.min(axis=1) - slack[:, 0] > 1e-3 * np.maximum(np.abs(value), 1.0)
    # Relative to the derivative, floored at 1e-3 of the value (or of 1) per unit of x: a
    # facet whose slack does not depend on the design (an exactly zero gradient; a WCW
    # margin of exactly 0 outside the WCW) leaves only rounding to compare.
    scale = np.maximum(np.abs(ad), 1e-3 * np.maximum(np.abs(value), 1.0))
    error = np.abs(fd - ad) / scale
    assert np.all(error[away] <= 1e-6), (name, np.sort(error[away])[-5:])
    return int(away.sum())


PLANAR_BOX = (np.full(2, -np.pi), np.full(2, np.pi))
SPATIAL_BOX = (
    np.array([0.3, 0.3, 0.3, -0.2, -0.2, -0.2]),
    np.array([0.7, 0.7, 0.7, 0.2, 0.2, 0.2]),
)


@pytest.fixture(scope="module")
def planar() -> dsn.Design:
    return dsn.design(
        cablecap.robots.paper_planar(),
        {"platform-attachments": 0.05, "base-attachments": 0.2, "force-max": 50.0, "masses": 0.5},
    )


def test_vector_maps_to_the_robot(planar: dsn.Design) -> None:
    robot = planar.robot
    assert planar.axes == "xz"  # R_Y joints: the plane of motion
    assert planar.size == 4 * 2 + 4 * 2 + 4 + 2
    assert planar.robot_at(planar.x0) == robot
    x = planar.x0.copy()
    k = planar.labels.index("cable 3 attachment 1 x")
    x[k] += 0.125
    moved = planar.robot_at(x)
    assert moved.cables[2].attachments[0].location == (0.625, 0.0, 0.0)
    assert moved.cables[2].f_max == robot.cables[2].f_max
    f = planar.labels.index("cable 2 f_max")
    lo, hi = planar.bounds
    assert (lo[f], hi[f]) == (200.0, 300.0)
    assert lo[planar.labels.index("link link 1 mass")] == 0.5


def test_bad_designs_name_the_culprit(planar: dsn.Design) -> None:
    robot = planar.robot
    with pytest.raises(cablecap.InputError, match="'frame-scale'"):
        dsn.design(robot, {"frame-scale": 0.1})
    with pytest.raises(cablecap.InputError, match="half-width"):
        dsn.design(robot, {"force-max": -1.0})
    with pytest.raises(cablecap.InputError, match=r"shape \(22,\)"):
        planar.robot_at(np.zeros(3))
    with pytest.raises(cablecap.InputError, match="'worst'"):
        dsn.objective(planar, np.zeros((1, 2)), "worst")


def test_planar_gradients_match_finite_differences(planar: dsn.Design) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=1)
    kept = _check_gradients(planar, "seacm", x, q, u)
    assert kept >= PAIRS // 2  # the rest sit within 0.1 % of a facet switch
    # The traced robot is the robot: the engine's own kernel (scan over subsets, m > d + 1)
    # on the validated robot of one design gives the same SEACM.
    with jax.enable_x64(True):
        values = np.asarray(_value_and_grad(planar, "seacm")(x, q)[0][1])
    engine = cablecap.seacm(planar.robot_at(x[0]), q[:8])
    np.testing.assert_allclose(values[:1], engine[:1], rtol=1e-11)


def test_planar_kappa_gradient_in_the_masses(planar: dsn.Design) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=2)
    _check_gradients(planar, "kappa", x, q, u)
    # Against the engine's bisection (an independent eigenvalue method), at the start.
    with jax.enable_x64(True):
        start = np.broadcast_to(planar.x0, x.shape)
        values = np.asarray(_value_and_grad(planar, "kappa")(start, q)[0][1])
    np.testing.assert_allclose(values, cablecap.kappa(planar.robot, q), rtol=1e-12)


@pytest.mark.parametrize("name", ["capacity_margin", "wcw_margin"])
def test_planar_margin_gradients(planar: dsn.Design, name: str) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=4)
    x, q, u = x[:50], q[:50], u[:50]
    assert _check_gradients(planar, name, x, q, u) >= 25
    with jax.enable_x64(True):
        start = np.broadcast_to(planar.x0, x.shape)
        values = np.asarray(_value_and_grad(planar, name)(start, q)[0][1])
    if name == "capacity_margin":  # the engine's general facet kernel (minors and an SVD)
        engine = cablecap.capacity_margin(planar.robot, q, WRENCHES)
        np.testing.assert_allclose(values, engine, rtol=1e-10, atol=1e-9)
    else:  # > 0 exactly where the engine finds wrench closure
        np.testing.assert_array_equal(values > 1e-9, cablecap.wrench_closure(planar.robot, q))


def test_spatial_gradients_match_finite_differences() -> None:
    d = dsn.design(
        cablecap.robots.paper_spatial(), {"platform-attachments": 0.1, "base-attachments": 0.1}
    )
    assert d.size == 7 * 3 * 2
    x, q, u = _pairs(d, *SPATIAL_BOX, seed=3)
    assert _check_gradients(d, "seacm", x, q, u) >= PAIRS // 2
    with jax.enable_x64(True):
        values = np.asarray(_value_and_grad(d, "seacm")(x, q)[0][1])
    # The engine (Householder kernel, m = d + 1) on the validated robot of one design.
    assert values[0] == pytest.approx(float(cablecap.seacm(d.robot_at(x[0]), q[0])), rel=1e-11)


def _in_hull(point: np.ndarray, vertices: np.ndarray) -> float:
    """Distance of ``point`` to the convex hull of ``vertices (k, n)``: a least-squares
    fit with nonnegative weights and a heavily weighted row for sum(w) = 1."""
    a = np.vstack([vertices.T, 1e6 * np.ones(len(vertices))])
    b = np.concatenate([point, [1e6]])
    w, _ = scipy.optimize.nnls(a, b)
    return float(np.linalg.norm(vertices.T @ w - point))


def test_surrogate_gradient_tends_to_a_subgradient_at_a_switch() -> None:
    """The worst case over {q, -q} of the mirror-symmetric planar robot is a tie (the
    mirror maps one pose's set onto the other's): the soft-min's gradient must tend, as
    T -> 0, into the convex hull of the tied facets' gradients (the Clarke
    subdifferential), and away from each single one."""
    robot = cablecap.robots.paper_planar()
    d = dsn.design(robot, {"base-attachments": 0.2})
    q = np.array([[1.0, -0.5], [-1.0, 0.5]])
    obj = dsn.objective(d, q, "worst-seacm")
    with jax.enable_x64(True):
        facets, valid = _facets(d)(d.x0, q)
        jac = jax.jit(jax.jacfwd(lambda x: dsn.facets(d, x, q)[0]))(jnp.asarray(d.x0))
    values = np.where(np.asarray(valid), np.asarray(facets), np.inf).reshape(-1)
    grads = np.asarray(jac).reshape(-1, d.size)
    worst = values.min()
    active = values <= worst + 1e-9 * abs(worst)
    tied = grads[active]
    assert {int(i) // facets.shape[1] for i in np.flatnonzero(active)} == {0, 1}  # both poses
    assert np.ptp(tied, axis=0).max() > 1e-3 * np.abs(tied).max()  # a real switch
    distances = []
    for factor in (1e-1, 1e-2, 1e-3, 1e-4):
        soft, grad, hard = obj.surrogate(d.x0, factor * abs(worst))
        assert hard == pytest.approx(worst, rel=1e-12)
        # The bias is one-sided and at most T log K (K valid facets over both poses).
        assert worst - factor * abs(worst) * np.log(np.isfinite(values).sum()) <= soft <= worst
        distances.append(_in_hull(grad, tied))
    size = np.abs(tied).max()
    assert distances[-1] <= 1e-9 * size
    assert all(b <= a + 1e-12 * size for a, b in zip(distances, distances[1:], strict=False))
    assert min(np.linalg.norm(grad - g) for g in tied) > 1e-3 * size


def test_cli_design_enlarges_the_planar_static_workspace(tmp_path: Path) -> None:
    """Base attachments +-0.2 m, static-workspace fraction: optimised on a 6-degree grid,
    the saved model's fraction on the paper's 1-degree grid is recomputed by the engine
    from the TOML file and is larger than the paper robot's (87.1 %, README)."""
    out = tmp_path / "planar.toml"
    result = CliRunner().invoke(
        app,
        [
            "design", "paper-planar", "--vary", "base-attachments=0.2",
            "--region", "q1=-180:180:6", "--region", "q2=-180:180:6", "--deg",
            "--objective", "sw-fraction", "--iterations", "6", "--out", str(out),
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = tmp_path / "planar-report"
    names = {p.name for p in report.iterdir()}
    assert {"history.png", "seacm_before_after.png", "layout.png", "report.json"} <= names
    fine = cablecap.make_grid(
        cablecap.robots.paper_planar(),
        {"q1": (-np.pi, np.pi, np.pi / 180), "q2": (-np.pi, np.pi, np.pi / 180)},
    )
    before = cablecap.static_equilibrium(cablecap.robots.paper_planar(), fine.points()).mean()
    after = cablecap.static_equilibrium(cablecap.load(out), fine.points()).mean()
    assert before == pytest.approx(0.871, abs=5e-4)
    assert after > before + 0.01


def test_cli_design_refuses_bad_options(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app,
        ["design", "paper-planar", "--vary", "base-attachments", "--region", "q1=0:1:1",
         "--fix", "q2=0", "--out", str(tmp_path / "x.toml")],
    )  # fmt: skip
    assert result.exit_code == 2
    assert "--vary 'base-attachments': expected GROUP=HALF_WIDTH" in result.output
    result = CliRunner().invoke(
        app,
        ["design", "paper-planar", "--vary", "base-attachments=0.1", "--region", "q1=0:1",
         "--fix", "q2=0", "--out", str(tmp_path / "x.toml")],
    )  # fmt: skip
    assert result.exit_code == 2
    assert "--region" in result.output


def test_objectives_and_the_force_budget() -> None:
    """Every objective's exact value equals its reduction of the engine's SEACM; with a
    force budget (SLSQP) the optimised bounds respect it and the worst case does not drop."""
    robot = cablecap.robots.paper_planar()
    d = dsn.design(robot, {"force-max": 100.0})
    region = np.deg2rad([[0.0, 150.0], [-30.0, -15.0], [60.0, 20.0], [-100.0, 40.0]])
    engine = cablecap.seacm(robot, region)
    for kind in dsn.OBJECTIVES:
        obj = dsn.objective(d, region, kind, threshold=50.0)
        expected = {
            "worst-seacm": engine.min(),
            "mean-seacm": engine.mean(),
            "seacm-fraction": np.mean(engine >= 50.0),
            "sw-fraction": np.mean(engine >= 0.0),
        }[kind]
        assert obj.hard(d.x0) == pytest.approx(expected, rel=1e-11)
    obj = dsn.objective(d, region, "worst-seacm")
    budget = float(robot.f_max.sum()) + 40.0
    result = dsn.optimize(obj, max_iter=10, force_budget=budget)
    assert result.x.sum() <= budget + 1e-6
    assert result.after >= result.before
    assert result.robot.f_max.tolist() == result.x.tolist()
    with pytest.raises(cablecap.InputError, match="below the start"):
        dsn.optimize(obj, force_budget=100.0)
