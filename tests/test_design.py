"""cablecap.design: the parameter vector <-> robot mapping, the metrics' gradients against
central finite differences (and the engine's values), the soft-min surrogate at a facet
switch, the design loop end to end through the CLI (planar robot, static workspace), and
issue 12's later items: principal moments, the frame scale, scales of pose-dependent force
bounds and the minimum cable length (binding, its Jacobian against lengths by hand).

Compile time dominates here: every check of one robot shares one compiled program (a
design per pose, :func:`cablecap.design.metric`, so one reverse pass gives every pair's
gradient, its facets come along, and the finite differences reuse the same shapes); the
planar fixture varies every group at once, and the constraint tests share one design.
"""

from __future__ import annotations

import dataclasses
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
import strict_json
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
    _physical(d, x)
    q = rng.uniform(low, high, size=(PAIRS, d.robot.dof))
    u = rng.normal(size=(PAIRS, d.size))
    return x, q, u / np.linalg.norm(u, axis=1, keepdims=True)


def _physical(d: dsn.Design, x: np.ndarray) -> None:
    """Moves each link's third principal moment into [|I1 - I2|, I1 + I2], where all three
    triangle inequalities hold (the paper's planar rods sit on one: 1/12 = 1/12 + 0), so
    the random designs are physical bodies."""
    for k in range(len(d.robot.links)):
        at = [j for j, (g, i, _, _) in enumerate(d.entries) if g == "inertias" and i == k]
        if at:
            a, b = x[:, at[0]], x[:, at[1]]
            x[:, at[2]] = np.clip(x[:, at[2]], np.abs(a - b), a + b)


def _along(d: dsn.Design, u: np.ndarray, groups: tuple[str, ...]) -> np.ndarray:
    """The directions ``u`` restricted to the entries of ``groups``, unit length again."""
    keep = np.array([g in groups for g, *_ in d.entries])
    v = np.where(keep, u, 0.0)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


#: The desired wrench set of the capacity-margin checks: a box of +-5 N m on each joint.
WRENCHES = cablecap.box([5.0, 5.0])


def _extra(name: str) -> dict[str, Any]:
    return {"desired_wrenches": WRENCHES} if name == "capacity_margin" else {}


@functools.cache
def _value_and_grad(d: dsn.Design, name: str) -> Callable[..., Any]:
    """Per pose, the metric and its gradient in that pose's own design, and (but for kappa)
    every facet's value and validity: one program (compiling the facets apart cost as
    much again)."""

    def total(x: jax.Array, q: jax.Array) -> tuple[jax.Array, tuple[jax.Array, ...]]:
        values = dsn.metric(d, x, q, name=name, **_extra(name))
        if name == "kappa":
            return values.sum(), (values,)
        return values.sum(), (values, *dsn.facets(d, x, q, name=name, **_extra(name)))

    with jax.enable_x64(True):
        return jax.jit(jax.value_and_grad(total, has_aux=True))


def _values(d: dsn.Design, name: str, x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The metric at every pair, by the program of :func:`_value_and_grad`."""
    with jax.enable_x64(True):
        return np.asarray(_value_and_grad(d, name)(x, q)[0][1][0])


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
        (_, (value, *facets)), grad = fn(x, q)
        stencil = {k: fn(x + k * STEP * u, q)[0][1] for k in (-2, -1, 1, 2)}
    fd = (
        8 * (np.asarray(stencil[1][0]) - np.asarray(stencil[-1][0]))
        - (np.asarray(stencil[2][0]) - np.asarray(stencil[-2][0]))
    ) / (12 * STEP)
    ad = np.einsum("pn,pn->p", np.asarray(grad), u)
    value = np.asarray(value)
    away = np.ones(len(x), dtype=bool)  # kappa: the top eigenvalues are simple here
    if name != "kappa":
        # Away from a switch: the runner-up facet (a different value: parallel generators
        # give the same facet twice) is 0.1 % of the value above the active one, far more
        # than the stencil moves it (4 h |grad| <= 4e-5 |grad|).
        masked = np.where(np.asarray(facets[1]), np.asarray(facets[0]), np.inf)
        slack = np.sort(masked, axis=1)
        distinct = np.where(slack - slack[:, :1] > 1e-12 * np.abs(slack[:, :1]), slack, np.inf)
        away = distinct.min(axis=1) - slack[:, 0] > 1e-3 * np.maximum(np.abs(value), 1.0)
        # And the active facet stays the minimum at every point of the stencil: a steep
        # direction (the spatial robot's moments, 0.004 kg m^2, moved by 2e-5) can cross
        # a switch that the 0.1 % margin does not see.
        active = np.argmin(masked, axis=1)[:, None]
        for _, moved, ok in stencil.values():
            moved = np.where(np.asarray(ok), np.asarray(moved), np.inf)
            own = np.take_along_axis(moved, active, axis=1)[:, 0]
            away &= own <= moved.min(axis=1) + 1e-12 * np.abs(own)
    # Relative to the derivative, floored at 1e-3 of the value (or of 1) per unit of x: a
    # facet whose slack does not depend on the design (an exactly zero gradient; a WCW
    # margin of exactly 0 outside the WCW) leaves only rounding to compare. Floored too at
    # 1 % of the gradient's size on u's entries: a direction nearly orthogonal to the
    # gradient sums terms that cancel (the spatial robot's moments: terms of 7, a sum of
    # 6e-4), and the stencil's rounding is that of the terms.
    size = np.linalg.norm(np.where(u != 0, np.asarray(grad), 0.0), axis=1)
    scale = np.maximum(np.abs(ad), np.maximum(1e-2 * size, 1e-3 * np.maximum(np.abs(value), 1.0)))
    error = np.abs(fd - ad) / scale
    assert np.all(error[away] <= 1e-6), (name, np.sort(error[away])[-5:])
    return int(away.sum())


PLANAR_BOX = (np.full(2, -np.pi), np.full(2, np.pi))
SPATIAL_BOX = (
    np.array([0.3, 0.3, 0.3, -0.2, -0.2, -0.2]),
    np.array([0.7, 0.7, 0.7, 0.2, 0.2, 0.2]),
)


#: The new groups of issue 12, checked on their own directions beside the joint ones.
NEW_GROUPS = ("inertias", "frame-scale")


@pytest.fixture(scope="module")
def planar() -> dsn.Design:
    """Every group at once: one compiled program per metric checks them all."""
    return dsn.design(
        cablecap.robots.paper_planar(),
        {
            "platform-attachments": 0.05,
            "base-attachments": 0.2,
            "force-max": 50.0,
            "masses": 0.5,
            "inertias": 0.03,
            "frame-scale": 0.2,
        },
    )


def test_vector_maps_to_the_robot(planar: dsn.Design) -> None:
    robot = planar.robot
    assert planar.axes == "xz"  # R_Y joints: the plane of motion
    assert planar.size == 4 * 2 + 4 * 2 + 4 + 2 + 2 * 3 + 1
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
    # Moments: a zero one stays >= 0, the scale is relative.
    k = planar.labels.index("link link 2 Izz")
    assert (planar.x0[k], lo[k], hi[k]) == (0.0, 0.0, 0.03)
    k = planar.labels.index("frame scale")
    assert (planar.x0[k], lo[k], hi[k]) == (1.0, 0.8, 1.2)


def test_bad_designs_name_the_culprit(planar: dsn.Design) -> None:
    robot = planar.robot
    with pytest.raises(cablecap.InputError, match="'frame-size'"):
        dsn.design(robot, {"frame-size": 0.1})
    with pytest.raises(cablecap.InputError, match="half-width"):
        dsn.design(robot, {"force-max": -1.0})
    with pytest.raises(cablecap.InputError, match=r"shape \(29,\)"):
        planar.robot_at(np.zeros(3))
    with pytest.raises(cablecap.InputError, match="'worst'"):
        dsn.objective(planar, np.zeros((1, 2)), "worst")


def test_planar_gradients_match_finite_differences(planar: dsn.Design) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=1)
    kept = _check_gradients(planar, "seacm", x, q, u)
    assert kept >= PAIRS // 2  # the rest sit within 0.1 % of a facet switch
    # The new groups on their own (the same program): a wrong inertia or scale gradient
    # could hide in a direction the attachments dominate.
    assert _check_gradients(planar, "seacm", x, q, _along(planar, u, NEW_GROUPS)) >= PAIRS // 2
    # The traced robot is the robot: the engine's own kernel (scan over subsets, m > d + 1)
    # on the validated robot of one design gives the same SEACM.
    values = _values(planar, "seacm", x, q)
    engine = cablecap.seacm(planar.robot_at(x[0]), q[:8])
    np.testing.assert_allclose(values[:1], engine[:1], rtol=1e-11)


def test_planar_kappa_gradient_in_the_masses(planar: dsn.Design) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=2)
    _check_gradients(planar, "kappa", x, q, u)
    _check_gradients(planar, "kappa", x, q, _along(planar, u, ("masses", "inertias")))
    # Against the engine's bisection (an independent eigenvalue method), at the start.
    start = np.broadcast_to(planar.x0, x.shape)
    values = _values(planar, "kappa", start, q)
    np.testing.assert_allclose(values, cablecap.kappa(planar.robot, q), rtol=1e-12)


@pytest.mark.parametrize("name", ["capacity_margin", "wcw_margin"])
def test_planar_margin_gradients(planar: dsn.Design, name: str) -> None:
    x, q, u = _pairs(planar, *PLANAR_BOX, seed=4)
    x, q, u = x[:50], q[:50], u[:50]
    assert _check_gradients(planar, name, x, q, u) >= 25
    start = np.broadcast_to(planar.x0, x.shape)
    values = _values(planar, name, start, q)
    if name == "capacity_margin":  # the engine's general facet kernel (minors and an SVD)
        engine = cablecap.capacity_margin(planar.robot, q, WRENCHES)
        np.testing.assert_allclose(values, engine, rtol=1e-10, atol=1e-9)
    else:  # > 0 exactly where the engine finds wrench closure
        np.testing.assert_array_equal(values > 1e-9, cablecap.wrench_closure(planar.robot, q))


def test_spatial_gradients_match_finite_differences() -> None:
    d = dsn.design(
        cablecap.robots.paper_spatial(),
        {
            "platform-attachments": 0.1,
            "base-attachments": 0.1,
            "inertias": 0.001,
            "frame-scale": 0.1,
        },
    )
    assert d.size == 7 * 3 * 2 + 3 + 1
    x, q, u = _pairs(d, *SPATIAL_BOX, seed=3)
    assert _check_gradients(d, "seacm", x, q, u) >= PAIRS // 2
    # The new groups on their own, through the same compiled program.
    assert _check_gradients(d, "seacm", x, q, _along(d, u, NEW_GROUPS)) >= PAIRS // 2
    values = _values(d, "seacm", x, q)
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
    result = CliRunner().invoke(
        app,
        ["design", "paper-planar", "--vary", "frame-scale=0.1", "--min-cable-length", "-1",
         *SHORT_CLI, "--out", str(tmp_path / "x.toml")],
    )  # fmt: skip
    assert result.exit_code == 2
    assert "--min-cable-length must be > 0" in result.output


#: A region whose worst-case SEACM grows with the frame while cables 1 and 3 shorten
#: (0.396 m at scale 1, 0.344 m at 1.2): a 2 x 2 grid, and the same on the command line.
SHORT_REGION = {"q1": (-np.pi / 3, np.pi / 3, 2 * np.pi / 3), "q2": (0.0, np.pi / 2, np.pi / 2)}
SHORT_CLI = ["--region", "q1=-60:60:120", "--region", "q2=0:90:90", "--deg"]
SHORTEST = 0.36

#: The design of the objective, force-budget, minimum-length and CLI-constraint tests: one
#: design and one region, so they share its compiled programs. The rods' moments sit on
#: the triangle inequality (1/12 = 1/12 + 0), so every optimisation of it keeps that too.
SHARED = (("force-max", 100.0), ("inertias", 0.05), ("frame-scale", 0.2))
SHARED_CLI = ["--vary", "force-max=100", "--vary", "inertias=0.05", "--vary", "frame-scale=0.2"]


def test_objectives_and_the_force_budget() -> None:
    """Every objective's exact value equals its reduction of the engine's SEACM; with a
    force budget (SLSQP) the optimised bounds respect it and the worst case does not drop."""
    robot = cablecap.robots.paper_planar()
    d = dsn.design(robot, SHARED)
    region = cablecap.make_grid(robot, SHORT_REGION)
    engine = cablecap.seacm(robot, region.points()).reshape(-1)
    middle = float(np.median(engine))  # a threshold half the poses meet
    for kind in dsn.OBJECTIVES:
        obj = dsn.objective(d, region, kind, threshold=middle)
        expected = {
            "worst-seacm": engine.min(),
            "mean-seacm": engine.mean(),
            "seacm-fraction": np.mean(engine >= middle),
            "sw-fraction": np.mean(engine >= 0.0),
        }[kind]
        assert obj.hard(d.x0) == pytest.approx(expected, rel=1e-11)
    obj = dsn.objective(d, region, "worst-seacm")
    budget = float(robot.f_max.sum()) + 40.0
    result = dsn.optimize(obj, max_iter=10, force_budget=budget)
    forces = result.x[:4]
    assert forces.sum() <= budget + 1e-6
    assert result.after >= result.before
    assert result.robot.f_max.tolist() == forces.tolist()
    # The moments moved (Iyy, the one the dynamics see, and the others with it) and stayed
    # a body's: each at most the sum of the other two.
    moments = result.x[4:10].reshape(2, 3)
    assert np.abs(moments - d.x0[4:10].reshape(2, 3)).max() > 1e-3
    assert np.all(2 * moments.max(axis=1) <= moments.sum(axis=1) + 1e-12)
    with pytest.raises(cablecap.InputError, match="below the start"):
        dsn.optimize(obj, force_budget=100.0)


# ---------------------------------------------------------------------------------------------
# Issue 12's remaining groups and the cable-length constraint
# ---------------------------------------------------------------------------------------------


def _pose_batch(x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One design and a few poses padded to the PAIRS shapes of the shared compiled
    programs (the padding repeats the first pose)."""
    xs = np.broadcast_to(x, (PAIRS, x.size))
    qs = np.concatenate([q, np.repeat(q[:1], PAIRS - len(q), 0)])
    return xs, qs


def test_frame_scale_is_the_frame_multiplied(planar: dsn.Design, tmp_path: Path) -> None:
    """``frame-scale`` s is the robot whose base attachments are s times the original
    (built here by hand): the same robot, the same SEACM by the engine's kernel; with
    ``base-attachments`` too, the moved points are scaled."""
    robot = planar.robot
    x = planar.x0.copy()
    x[planar.labels.index("frame scale")] = 1.15
    by_hand = dataclasses.replace(
        robot,
        cables=tuple(
            dataclasses.replace(
                c,
                attachments=tuple(
                    cablecap.Attachment(0, tuple(1.15 * v for v in a.location), a.reference)
                    if a.link == 0
                    else a
                    for a in c.attachments
                ),
            )
            for c in robot.cables
        ),
    )
    assert planar.robot_at(x) == by_hand
    q = np.deg2rad([[10.0, 20.0], [-40.0, 60.0], [120.0, -30.0]])
    values = _values(planar, "seacm", *_pose_batch(x, q))
    np.testing.assert_allclose(values[:3], cablecap.seacm(by_hand, q), rtol=1e-11)
    x[planar.labels.index("cable 1 attachment 1 x")] = -0.4
    assert planar.robot_at(x).cables[0].attachments[0].location == (1.15 * -0.4, 0.0, 0.0)
    # The scaled robot is what the model file holds.
    path = cablecap.save(planar.robot_at(x), tmp_path / "scaled.toml")
    assert cablecap.load(path) == planar.robot_at(x)


def test_inertias_are_principal_moments(planar: dsn.Design, tmp_path: Path) -> None:
    """``inertias`` varies principal moments: the robot of a vector is the one built by
    hand with that tensor (and the TOML file holds it); moments breaking the triangle
    inequality are refused; a non-diagonal tensor keeps its principal axes."""
    robot = planar.robot
    x = planar.x0.copy()
    x[planar.labels.index("link link 2 Iyy")] = 0.1
    x[planar.labels.index("link link 2 Izz")] = 0.02
    rod = ((1 / 12, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.02))
    by_hand = dataclasses.replace(
        robot, links=(robot.links[0], dataclasses.replace(robot.links[1], inertia=rod))
    )
    assert planar.robot_at(x) == by_hand
    path = cablecap.save(planar.robot_at(x), tmp_path / "inertia.toml")
    assert cablecap.load(path) == by_hand
    # Iyy 0.1 > Ixx + Izz = 1/12: not a body.
    x[planar.labels.index("link link 2 Izz")] = 0.0
    with pytest.raises(cablecap.InputError, match="link 'link 2' inertias"):
        planar.robot_at(x)
    assert planar.inertia_violation(x) == pytest.approx((0.1 - 1 / 12) / 0.1)
    # A tilted body: I = R diag(m) R^T, R a rotation about (1, 2, 2) / 3 by 0.7 rad.
    axis = np.array([1.0, 2.0, 2.0]) / 3
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(0.7) * k + (1 - np.cos(0.7)) * k @ k
    moments = np.array([0.004, 0.008, 0.011])
    spatial = cablecap.robots.paper_spatial()
    tilted = dataclasses.replace(
        spatial,
        links=(dataclasses.replace(spatial.links[0], inertia=rot @ np.diag(moments) @ rot.T),),
    )
    d = dsn.design(tilted, {"inertias": 0.002})
    assert d.labels == ("link platform I1", "link platform I2", "link platform I3")
    np.testing.assert_allclose(d.x0, moments, rtol=1e-12)
    assert d.robot_at(d.x0) == tilted
    new = moments + np.array([0.001, -0.0015, 0.0005])
    inertia = np.array(d.robot_at(new).links[0].inertia)
    np.testing.assert_allclose(inertia, rot @ np.diag(new) @ rot.T, atol=1e-15)
    # The traced robot carries the same tensor, and its derivative in moment i is the
    # principal axis' outer product r_i r_i^T (what the dynamics differentiate through).
    with jax.enable_x64(True):

        def traced(v: jax.Array) -> jax.Array:
            return jnp.stack([jnp.stack(row) for row in d.traced(v).links[0].inertia])

        np.testing.assert_allclose(traced(jnp.asarray(new)), inertia, atol=1e-15)
        jac = np.asarray(jax.jacfwd(traced)(jnp.asarray(new)))
    for i in range(3):
        np.testing.assert_allclose(jac[..., i], np.outer(rot[:, i], rot[:, i]), atol=1e-14)


def test_robot_at_keeps_what_it_does_not_vary() -> None:
    """Pulleys, springs (their base anchors scaled with the frame) and the rest of the
    robot pass through :meth:`Design.robot_at`; ``frame-scale`` refuses pulleys."""
    base = cablecap.robots.paper_planar()
    pulley = cablecap.Pulley((-0.5, 0.0, 0.0), (0.0, 0.0, 1.0), 0.02)
    with_pulley = dataclasses.replace(
        base, cables=(dataclasses.replace(base.cables[0], pulley=pulley), *base.cables[1:])
    )
    d = dsn.design(with_pulley, {"masses": 0.1})
    assert d.robot_at(d.x0) == with_pulley
    with pytest.raises(cablecap.InputError, match="'frame-scale': cable 'cable 1' has a pulley"):
        dsn.design(with_pulley, {"frame-scale": 0.1})
    spring = cablecap.Spring(
        "spring",
        (cablecap.Attachment(0, (0.3, 0.0, 0.2)), cablecap.Attachment(1, (0.0, 0.0, 0.6))),
        50.0,
        0.2,
    )
    sprung = dataclasses.replace(base, springs=(spring,))
    d = dsn.design(sprung, {"frame-scale": 0.2})
    moved = d.robot_at(np.array([1.1]))
    assert moved.springs[0].attachments[0].location == (1.1 * 0.3, 0.0, 1.1 * 0.2)
    assert moved.springs[0].attachments[1] == spring.attachments[1]


def _pose_dependent() -> cablecap.Robot:
    """The planar robot with a pose-dependent upper bound, a different phase per cable."""

    def bounds(q: jax.Array) -> tuple[jax.Array, jax.Array]:
        return jnp.zeros(4), 250.0 * (1.0 + 0.3 * jnp.cos(q[0] + jnp.arange(4.0)))

    return dataclasses.replace(cablecap.robots.paper_planar(), force_bounds=bounds)


def test_force_max_scales_a_pose_dependent_bound() -> None:
    """With pose-dependent force bounds ``force-max`` varies a scale per cable: the
    robot's bound is the original times the scale, and the SEACM gradient in the scales
    (one design per pose, a vmap over designs) matches finite differences."""
    robot = _pose_dependent()
    d = dsn.design(robot, {"force-max": 0.3})
    assert d.labels[0] == "cable 1 f_max scale"
    assert d.robot_at(d.x0) == robot
    np.testing.assert_array_equal(d.bounds[0], np.full(4, 0.7))
    x, q, u = _pairs(d, *PLANAR_BOX, seed=5)
    x, q, u = x[:40], q[:40], u[:40]
    scaled = d.robot_at(x[0])
    assert scaled.force_bounds is not None and robot.force_bounds is not None
    with jax.enable_x64(True):
        for pose in q[:3]:
            lo, hi = scaled.force_bounds(jnp.asarray(pose))
            lo0, hi0 = robot.force_bounds(jnp.asarray(pose))
            np.testing.assert_array_equal(lo, lo0)
            np.testing.assert_allclose(hi, np.asarray(hi0) * x[0], rtol=1e-15)
    assert _check_gradients(d, "seacm", x, q, u) >= 20
    values = _values(d, "seacm", x, q)
    assert values[0] == pytest.approx(float(cablecap.seacm(scaled, q[0])), rel=1e-11)
    obj = dsn.objective(d, q[:2])
    # The objective's path (one design for the region, no vmap) gives the same robot.
    assert obj.seacm(x[0])[0] == pytest.approx(values[0], rel=1e-12)
    with pytest.raises(cablecap.InputError, match="pose-dependent"):
        dsn.optimize(obj, temperatures=[1.0], force_budget=1000.0)


def _planar_lengths(robot: cablecap.Robot, scale: float, poses: np.ndarray) -> np.ndarray:
    """Cable lengths ``(N, m)`` of the planar robot with its frame scaled, by forward
    kinematics written out here (rotations about y, link 2 at 1 m along link 1)."""

    def rot(a: np.ndarray) -> np.ndarray:
        c, s = np.cos(a), np.sin(a)
        z = np.zeros_like(a)
        return np.stack([c, z, s, z, z + 1, z, -s, z, c], -1).reshape(-1, 3, 3)

    r1 = rot(poses[:, 0])
    r2 = r1 @ rot(poses[:, 1])
    frames = {1: (np.zeros((len(poses), 3)), r1), 2: (r1 @ np.array([0.0, 0.0, 1.0]), r2)}
    out = []
    for c in robot.cables:
        base, tip = c.attachments
        origin, r = frames[tip.link]
        local = np.array(tip.location) + np.array(robot.links[tip.link - 1].com)
        out.append(np.linalg.norm(origin + r @ local - scale * np.array(base.location), axis=1))
    return np.stack(out, 1)


def test_min_cable_length_binds_and_holds(tmp_path: Path) -> None:
    """The worst case grows with the frame (scale 1.2 would put cables 1 and 3 at 0.344
    m); with ``min_cable_length`` 0.36 m every cable of the saved model stays >= 0.36 m at
    every pose (the engine's lengths) and one sits on the bound. The constraint's values
    and Jacobian match lengths by hand and their finite differences."""
    robot = cablecap.robots.paper_planar()
    grid = cablecap.make_grid(robot, SHORT_REGION)
    poses = grid.points().reshape(-1, 2)
    d = dsn.design(robot, SHARED)
    obj = dsn.objective(d, grid, "worst-seacm")
    with pytest.raises(cablecap.InputError, match="min_cable_length"):
        dsn.optimize(obj, temperatures=[1.0], min_cable_length=-1.0)
    for scale in (0.85, 1.05, 1.15):
        x = d.x0.copy()
        x[-1] = scale
        lengths, jac = obj.shortest_cables(x)
        assert not jac[:, :-1].any()  # forces and moments do not move the cables
        by_hand = _planar_lengths(robot, scale, poses)
        np.testing.assert_allclose(lengths, by_hand.min(axis=0), rtol=1e-13)
        # Away from a change of shortest pose: the next pose's length (a different value:
        # link 1's cables do not see q2, so two poses tie exactly, with one gradient) is
        # 1 mm longer.
        ordered = np.sort(by_hand, axis=0)
        distinct = np.where(ordered - ordered[:1] > 1e-12, ordered, np.inf)
        assert np.all(distinct.min(axis=0) - ordered[0] > 1e-3)
        fd = sum(
            w * _planar_lengths(robot, scale + k * STEP, poses).min(axis=0)
            for k, w in ((2, -1), (1, 8), (-1, -8), (-2, 1))
        ) / (12 * STEP)
        np.testing.assert_allclose(jac[:, -1], fd, rtol=1e-7, atol=1e-9)
    assert _planar_lengths(robot, 1.2, poses).min() < SHORTEST < obj.shortest_cables(d.x0)[0].min()
    result = dsn.optimize(obj, max_iter=4, min_cable_length=SHORTEST)
    saved = cablecap.load(cablecap.save(result.robot, tmp_path / "scaled.toml"))
    with jax.enable_x64(True):
        lengths = cablecap.dynamics(saved, poses).lengths
    assert lengths.min() >= SHORTEST * (1 - 1e-9)
    assert lengths.min() <= SHORTEST * (1 + 1e-6)  # active: the frame stops short of 1.2
    assert result.after > result.before
    assert result.shortest_cables is not None
    np.testing.assert_allclose(result.shortest_cables, lengths.min(axis=0), rtol=1e-13)


def test_cli_design_frame_scale_with_a_minimum_length(tmp_path: Path) -> None:
    """``--vary force-max=100 --vary frame-scale=0.2 --min-cable-length 0.36`` writes a
    model that loads, whose base attachments are the paper robot's times the reported
    scale and whose f_max are the reported ones, its cables >= 0.36 m over the region."""
    out = tmp_path / "scaled.toml"
    result = CliRunner().invoke(
        app,
        ["design", "paper-planar", *SHARED_CLI, "--min-cable-length", "0.36", *SHORT_CLI,
         "--iterations", "4", "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = strict_json.loads((tmp_path / "scaled-report" / "report.json").read_text())
    assert report["min_cable_length"] == SHORTEST
    before, scale = report["parameters"]["frame scale"]
    assert before == 1.0 and 0.8 <= scale <= 1.2 and scale != 1.0
    loaded = cablecap.load(out)
    original = cablecap.robots.paper_planar()
    for c, c0 in zip(loaded.cables, original.cables, strict=True):
        base, base0 = c.attachments[0], c0.attachments[0]
        assert base.link == 0
        np.testing.assert_allclose(base.location, scale * np.array(base0.location), rtol=1e-15)
        assert c.attachments[1] == c0.attachments[1]
        assert c.f_max == report["parameters"][f"{c.name} f_max"][1]
    poses = cablecap.make_grid(original, SHORT_REGION).points().reshape(-1, 2)
    assert _planar_lengths(original, scale, poses).min() >= SHORTEST * (1 - 1e-9)
