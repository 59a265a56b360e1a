"""Cable interference: the exact distance kernels against dense sampling refined by
scipy.optimize, known cases, a robot whose cables cross, the clearance's gradient against
central differences, the shapes' TOML round trip and every bad input."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize, minimize_scalar

import cablecap
from cablecap import (
    Attachment,
    Box,
    Cable,
    Capsule,
    ConvexMesh,
    Cylinder,
    HalfSpace,
    Link,
    LoadError,
    ModelError,
    Robot,
    Sphere,
)
from cablecap import _distance as g
from cablecap._shape_distance import point_sd, segment_sd
from cablecap.interference import pairs, traced_clearances
from cablecap.shapes import signed_distance

jax.config.update("jax_enable_x64", True)

SETTINGS = settings(derandomize=True, max_examples=40, deadline=None, database=None)
coord = st.floats(-1.0, 1.0, allow_nan=False)
point3 = st.tuples(coord, coord, coord).map(np.array)

ROT30 = np.array(
    [[np.cos(0.5), -np.sin(0.5), 0.0], [np.sin(0.5), np.cos(0.5), 0.0], [0.0, 0.0, 1.0]]
) @ np.array([[1.0, 0.0, 0.0], [0.0, np.cos(0.3), -np.sin(0.3)], [0.0, np.sin(0.3), np.cos(0.3)]])

SHAPES = {
    "sphere": Sphere((0.1, -0.2, 0.3), 0.25),
    "capsule": Capsule((-0.3, 0.0, 0.1), (0.2, 0.3, -0.1), 0.15),
    "cylinder": Cylinder((0.0, -0.2, -0.3), (0.1, 0.3, 0.3), 0.2),
    "box": Box((0.1, 0.0, -0.1), (0.5, 0.3, 0.2), tuple(map(tuple, ROT30))),  # type: ignore[arg-type]
    "mesh": ConvexMesh(
        ((0.0, 0.0, 0.0), (0.6, 0.0, 0.1), (0.1, 0.5, 0.0), (0.2, 0.1, 0.5), (0.5, 0.4, 0.4))
    ),
    "half_space": HalfSpace((0.0, 0.0, -0.2), (0.1, 0.2, 1.0)),
}


# ------------------------------------------------------------------ references


def ref_segment_segment(p1, q1, p2, q2) -> float:
    """Over 2001 samples of the first segment's parameter, the distance to the second
    segment by clamped projection (exact for one point), then a golden-section search of
    that convex function of the parameter around the best sample."""
    d2 = q2 - p2

    def f(s: float) -> float:
        a = p1 + s * (q1 - p1)
        t = np.clip(np.dot(a - p2, d2) / np.dot(d2, d2), 0.0, 1.0)
        return float(np.linalg.norm(a - p2 - t * d2))

    grid = np.linspace(0.0, 1.0, 2001)
    values = np.array([f(s) for s in grid])
    k = int(np.argmin(values))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    # Golden-section search to the resolution of floats: f is convex, and V-shaped where the
    # segments cross, where scipy's bounded Brent stops at sqrt(eps) relative in s.
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(120):
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        lo, hi = (lo, b) if f(a) <= f(b) else (a, hi)
    return min(float(values.min()), f(0.5 * (lo + hi)))


def ref_segment_shape(shape, a, b) -> float:
    """Least signed distance over 2001 samples of the segment, refined by a bounded
    Brent search around the best (the function is convex along the segment)."""
    t = np.linspace(0.0, 1.0, 2001)
    values = signed_distance(shape, a + t[:, None] * (b - a))
    k = int(np.argmin(values))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, len(t) - 1)]
    res = minimize_scalar(
        lambda x: float(signed_distance(shape, a + x * (b - a))),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-13},
    )
    # Brent's tolerance is relative (1.5e-8): a dense look around its answer gets 1e-11.
    fine = np.clip(res.x + np.linspace(-1e-7, 1e-7, 20001), 0.0, 1.0)
    near = signed_distance(shape, a + fine[:, None] * (b - a))
    return min(float(values.min()), float(res.fun), float(near.min()))


@functools.cache
def _segseg():
    return jax.jit(lambda p1, q1, p2, q2: g.segment_segment(p1, q1, p2, q2))


@functools.cache
def _segshape(name: str):
    return jax.jit(lambda a, b: segment_sd(SHAPES[name], a, b))


def col(v) -> jax.Array:
    return jnp.asarray(np.asarray(v, dtype=float).reshape(3, 1))


def segseg(p1, q1, p2, q2) -> float:
    return float(_segseg()(col(p1), col(q1), col(p2), col(q2))[0])


# ------------------------------------------------------------------ segment-segment


@SETTINGS
@given(point3, point3, point3, point3)
def test_segment_segment_random(p1, q1, p2, q2) -> None:
    if np.linalg.norm(q1 - p1) < 1e-3 or np.linalg.norm(q2 - p2) < 1e-3:
        return
    assert segseg(p1, q1, p2, q2) == pytest.approx(ref_segment_segment(p1, q1, p2, q2), abs=1e-9)


@SETTINGS
@given(point3, point3, point3, st.floats(1e-12, 1e-4), st.floats(-0.5, 1.5))
def test_segment_segment_near_parallel(p1, q1, offset, tilt, shift) -> None:
    """The second segment: the first shifted along itself and sideways, tilted slightly."""
    d = q1 - p1
    if np.linalg.norm(d) < 1e-2:
        return
    side = np.cross(d, [0.3, 0.5, 0.7])
    p2 = p1 + shift * d + 0.1 * offset
    q2 = p2 + d + tilt * side
    assert segseg(p1, q1, p2, q2) == pytest.approx(ref_segment_segment(p1, q1, p2, q2), abs=1e-9)


@SETTINGS
@given(point3, point3, point3, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_segment_segment_touching(p1, q1, other, s, t) -> None:
    """A second segment through a point of the first: distance 0."""
    x = p1 + s * (q1 - p1)
    if np.linalg.norm(q1 - p1) < 1e-3 or np.linalg.norm(other - x) < 1e-3:
        return
    p2 = x - t * (other - x)
    q2 = x + (1 - t) * (other - x)
    assert segseg(p1, q1, p2, q2) == pytest.approx(0.0, abs=1e-12)


def test_segment_segment_known_cases() -> None:
    o, x, y, z = (np.array(v, float) for v in ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)))
    assert segseg(o, x, o + y, x + y) == pytest.approx(1.0, abs=1e-15)  # parallel
    assert segseg(o, x, 2 * x, 3 * x) == pytest.approx(1.0, abs=1e-15)  # collinear apart
    assert segseg(o, 2 * x, x, 3 * x) == pytest.approx(0.0, abs=1e-15)  # collinear overlap
    assert segseg(o, x, 0.5 * z - y + 0.5 * x, 0.5 * z + y + 0.5 * x) == pytest.approx(0.5)
    assert segseg(o, x, 2 * x + y, 2 * x - y) == pytest.approx(1.0)  # end to interior
    assert segseg(o, x, o, y) == pytest.approx(0.0, abs=1e-15)  # shared end


# ------------------------------------------------------------------ segment-shape


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_segment_shape_against_sampling(name: str) -> None:
    """Random segments outside, through and inside each shape (seeded)."""
    rng = np.random.default_rng(7)
    shape = SHAPES[name]
    kernel = _segshape(name)
    for _ in range(25):
        a, b = rng.uniform(-0.7, 0.7, 3), rng.uniform(-0.7, 0.7, 3)
        got = float(kernel(col(a), col(b))[0])
        assert got == pytest.approx(ref_segment_shape(shape, a, b), abs=1e-9), (a, b)


@pytest.mark.parametrize("name", ["box", "cylinder", "mesh"])
def test_segment_shape_grazing_and_near_faces(name: str) -> None:
    """Segments parallel to a face, just off it, and through a corner region."""
    rng = np.random.default_rng(3)
    shape = SHAPES[name]
    kernel = _segshape(name)
    pts = rng.uniform(-0.6, 0.6, (10, 3))
    for p in pts:
        # Push the point to the surface, then lay a segment along the surface tangent.
        depth = float(signed_distance(shape, p))
        grad = np.array([float(signed_distance(shape, p + 1e-6 * e)) - depth for e in np.eye(3)])
        grad /= np.linalg.norm(grad)
        on = p - depth * grad + 1e-7 * grad
        tangent = np.cross(grad, [0.2, 0.9, 0.1])
        a, b = on - 0.3 * tangent, on + 0.3 * tangent
        got = float(kernel(col(a), col(b))[0])
        assert got == pytest.approx(ref_segment_shape(shape, a, b), abs=1e-9)


def test_segment_box_exact_cases() -> None:
    box = Box((0.0, 0.0, 0.0), (2.0, 2.0, 2.0))
    f = jax.jit(lambda a, b: segment_sd(box, a, b))
    assert float(f(col((-3, 0, 2)), col((3, 0, 2)))[0]) == pytest.approx(1.0, abs=1e-15)
    assert float(f(col((2, 2, 0)), col((3, 3, 0)))[0]) == pytest.approx(np.sqrt(2), abs=1e-15)
    # Through the centre: the deepest point is 1 inside.
    assert float(f(col((-3, 0, 0)), col((3, 0, 0)))[0]) == pytest.approx(-1.0, abs=1e-15)
    # Inside, along a face: 0.25 deep.
    assert float(f(col((-0.5, 0.75, 0)), col((0.5, 0.75, 0)))[0]) == pytest.approx(-0.25)
    # A ConvexMesh of the same box gives the same values.
    mesh = ConvexMesh(tuple(tuple(c) for c in g.box_corners(np.ones(3))))
    m = jax.jit(lambda a, b: segment_sd(mesh, a, b))
    for a, b in (((-3, 0, 2), (3, 0, 2)), ((2, 2, 0), (3, 3, 0)), ((-3, 0.2, 0), (3, 0, 0.1))):
        assert float(m(col(a), col(b))[0]) == pytest.approx(float(f(col(a), col(b))[0]), abs=1e-12)


def test_point_and_shape_obstacle_known_cases() -> None:
    floor = HalfSpace((0.0, 0.0, 0.0), (0.0, 0.0, 2.0))
    assert float(point_sd(floor, col((0.3, 0.1, 0.5)))[0]) == pytest.approx(0.5)
    cyl = Cylinder((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.5)
    assert float(point_sd(cyl, col((1.0, 0.0, 0.5)))[0]) == pytest.approx(0.5)
    assert float(point_sd(cyl, col((0.0, 0.0, 0.5)))[0]) == pytest.approx(-0.5)
    assert float(point_sd(cyl, col((0.0, 0.0, 2.0)))[0]) == pytest.approx(1.0)


# ------------------------------------------------------------------ robots


def crossing_robot(diameter: float = 0.01, **extra) -> Robot:
    """A point mass (T_XYZ) with two cables whose attachments swap sides: at y = 0 both
    cables lie in the plane y = 0 and cross; at y != 0 they lie in two planes through the
    x axis and miss each other."""
    inertia = ((0.0, 0.0, 0.0),) * 3
    mass = Link("mass", "T_XYZ", mass=1.0, inertia=inertia, **extra)
    cables = (
        Cable(
            "a",
            (Attachment(0, (0.0, 0.0, 0.0)), Attachment(1, (0.1, 0.0, 0.05))),
            diameter=diameter,
        ),
        Cable(
            "b",
            (Attachment(0, (1.0, 0.0, 0.0)), Attachment(1, (-0.1, 0.0, -0.05))),
            diameter=diameter,
        ),
    )
    return Robot("crossing", (mass,), cables)


def test_crossing_cables_are_flagged_where_they_cross() -> None:
    robot = crossing_robot()
    (pair,) = pairs(robot)
    assert pair.kind == "cable-cable" and str(pair) == "cable 'a' segment 0 / cable 'b' segment 0"
    y = np.linspace(-0.2, 0.2, 41)
    q = np.stack([np.full_like(y, 0.5), y, np.full_like(y, 0.5)], axis=-1)
    got = cablecap.clearance(robot, q)
    assert got[20] == pytest.approx(-0.01, abs=1e-12)  # crossing: 0 minus two radii
    for k in (0, 10, 30, 40):
        a0, a1 = np.zeros(3), q[k] + (0.1, 0.0, 0.05)
        b0, b1 = np.array([1.0, 0.0, 0.0]), q[k] + (-0.1, 0.0, -0.05)
        assert got[k] == pytest.approx(ref_segment_segment(a0, a1, b0, b1) - 0.01, abs=1e-9)
    free = cablecap.interference_free(robot, q)
    assert free[0] and free[-1] and not free[20]
    assert list(np.flatnonzero(~free)) == list(np.flatnonzero(got < 0))
    c = cablecap.clearances(robot, q)
    assert c.values.shape == (41, 1) and c.pairs == (pair,)
    assert np.array_equal(c.clearance, got)


def test_no_pairs_gives_inf_and_shared_ends_are_exempt() -> None:
    inertia = ((0.0, 0.0, 0.0),) * 3
    mass = Link("mass", "T_XYZ", mass=1.0, inertia=inertia)
    # Two cables on one anchor of the mass: they touch there by design.
    cables = tuple(
        Cable(n, (Attachment(0, base), Attachment(1, (0.0, 0.0, 0.0))), diameter=0.01)
        for n, base in (("a", (0.0, 0.0, 1.0)), ("b", (1.0, 0.0, 1.0)))
    )
    robot = Robot("shared", (mass,), cables)
    assert pairs(robot) == ()
    got = cablecap.clearance(robot, np.zeros((2, 3, 3)))
    assert got.shape == (2, 3) and np.all(np.isinf(got)) and np.all(got > 0)
    assert cablecap.interference_free(robot, np.zeros(3))
    assert cablecap.clearances(robot, np.zeros((4, 3))).values.shape == (4, 0)


def test_attached_shape_interferes_only_when_entered() -> None:
    """A cable leaving the corner of its platform box outwards: + tolerance; turned so
    that it runs through the box: negative by the depth of its deepest point."""
    from cablecap.interference import ATTACHED_TOLERANCE

    box = Box((0.0, 0.0, 0.0), (0.2, 0.2, 0.2))
    robot = crossing_robot(shapes=(box,))
    robot = dataclasses.replace(
        robot,
        cables=(
            Cable(
                "a",
                (Attachment(0, (-1.0, 0.0, 0.0)), Attachment(1, (0.1, 0.0, 0.0))),
                diameter=0.01,
            ),
        ),
    )
    (pair,) = pairs(robot)
    assert pair.kind == "cable-link"
    # Mass at the origin: the cable arrives from -x at the face x = +0.1, through the box.
    # Deepest point: the box centre's x... the segment passes (0, 0, 0), 0.1 deep.
    q = np.array([[0.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])
    got = cablecap.clearances(robot, q)
    assert got.values[0, 0] == pytest.approx(ATTACHED_TOLERANCE - 0.1, abs=1e-12)
    assert got.values[1, 0] == pytest.approx(ATTACHED_TOLERANCE, abs=1e-12)  # leaves outwards
    # The attached pair counts in the least clearance only where it interferes.
    assert pair.attached and got.clearance[0] == got.values[0, 0]
    assert got.clearance[1] == np.inf and list(got.worst()) == [0, -1]
    assert list(cablecap.interference_free(robot, q)) == [False, True]


def spatial(platform: tuple = (), obstacles: tuple = (), diameter: float = 0.004) -> Robot:
    base = cablecap.robots.paper_spatial()
    link = dataclasses.replace(base.links[0], shapes=platform)
    cables = tuple(dataclasses.replace(c, diameter=diameter) for c in base.cables)
    return dataclasses.replace(base, links=(link,), cables=cables, obstacles=obstacles)


PLATFORM = Box((0.0, 0.0, 0.0), (0.3, 0.2, 0.1))
OBSTACLES = (
    Box((0.5, 0.5, 0.1), (0.2, 0.2, 0.2)),
    HalfSpace((0.0, 0.0, -0.05), (0.0, 0.0, 1.0)),
    Sphere((0.8, 0.2, 0.5), 0.05),
)


def test_box_platform_and_box_obstacle() -> None:
    robot = spatial((PLATFORM,), OBSTACLES)
    names = pairs(robot)
    kinds = [p.kind for p in names]
    assert kinds.count("cable-cable") == 21 and kinds.count("cable-link") == 7
    assert kinds.count("cable-obstacle") == 21 and kinds.count("link-obstacle") == 3
    q = np.array([[0.5, 0.5, 0.5, 0.0, 0.0, 0.0], [0.5, 0.5, 0.25, 0.0, 0.0, 0.2]])
    c = cablecap.clearances(robot, q)
    box_pair = names.index(next(p for p in names if p.kind == "link-obstacle"))
    # Platform bottom at z - 0.05, obstacle top at 0.2.
    assert c.values[0, box_pair] == pytest.approx(0.25, abs=1e-12)
    # Lowered and turned: overlapping by 0.2 + 0.05 - 0.25 ... the platform's bottom is
    # at 0.25 - 0.05 = 0.2 at c = 0 (turning about z keeps it): touching.
    assert c.values[1, box_pair] == pytest.approx(0.0, abs=1e-12)
    q_in = np.array([0.5, 0.5, 0.22, 0.0, 0.0, 0.3])
    assert float(cablecap.clearances(robot, q_in).values[box_pair]) == pytest.approx(-0.03)
    # Every cable-obstacle value against the sampled reference.
    seg = cablecap.multibody.frames  # noqa: F841 - the kernels' frames, checked through q
    for k, p in enumerate(names):
        if p.kind != "cable-obstacle" or p.b.number != 0:
            continue
        cab = robot.cables[int(p.a.owner.split()[-1]) - 1]
        a = np.asarray(cab.attachments[0].location)
        b = q[0, :3] + np.asarray(cab.attachments[1].location)
        want = ref_segment_shape(OBSTACLES[0], a, b) - 0.002
        assert c.values[0, k] == pytest.approx(want, abs=1e-9)


def test_box_box_against_optimizer() -> None:
    """Apart: the distance of the two boxes by L-BFGS-B over both boxes' points."""
    robot = spatial(
        (Box((0.0, 0.0, 0.0), (0.3, 0.2, 0.1), tuple(map(tuple, ROT30))),), OBSTACLES[:1]
    )
    names = pairs(robot)
    k = next(i for i, p in enumerate(names) if p.kind == "link-obstacle")
    rng = np.random.default_rng(5)
    q = np.column_stack(
        [rng.uniform(0.2, 0.8, (12, 2)), rng.uniform(0.35, 0.6, 12), rng.uniform(-1, 1, (12, 3))]
    )
    got = cablecap.clearances(robot, q).values[:, k]
    ha, hb = np.array([0.15, 0.1, 0.05]), np.array([0.1, 0.1, 0.1])
    for qi, v in zip(q, got, strict=True):
        rot = _euler_xyz(qi[3:]) @ ROT30

        def f(x, rot=rot, qi=qi):
            return float(np.sum((qi[:3] + rot @ x[:3] - np.array([0.5, 0.5, 0.1]) - x[3:]) ** 2))

        res = min(
            (
                minimize(f, x0, bounds=[*[(-h, h) for h in ha], *[(-h, h) for h in hb]], tol=1e-16)
                for x0 in rng.uniform(-0.05, 0.05, (4, 6))
            ),
            key=lambda r: r.fun,
        )
        want = np.sqrt(max(res.fun, 0.0))
        if want > 1e-6:
            assert v == pytest.approx(want, abs=1e-7)
        else:
            assert v <= 1e-7


def _euler_xyz(abc: np.ndarray) -> np.ndarray:
    a, b, c = abc
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def test_gradient_against_central_differences() -> None:
    """d clearances / dq by jax.jacfwd of the traced kernel against central differences,
    for every kind of pair (the crossing robot with a box and a sphere on its mass, a box,
    a floor and a sphere as obstacles), at random poses away from kinks."""
    shapes = (Box((0.0, 0.0, 0.0), (0.1, 0.12, 0.08)), Sphere((0.0, 0.0, 0.1), 0.03))
    robot = dataclasses.replace(
        crossing_robot(shapes=shapes),
        obstacles=(
            Box((0.5, 0.5, 0.1), (0.2, 0.2, 0.2), tuple(map(tuple, ROT30))),  # type: ignore[arg-type]
            HalfSpace((0.0, 0.0, -0.05), (0.0, 0.1, 1.0)),
            Sphere((0.8, 0.2, 0.5), 0.05),
        ),
    )
    kinds = {p.kind for p in pairs(robot)}
    assert kinds == {"cable-cable", "cable-link", "cable-obstacle", "link-obstacle"}
    f = jax.jit(lambda q: traced_clearances(robot, q))
    jac = jax.jit(jax.jacfwd(lambda q: traced_clearances(robot, q)))
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(4):
        q = np.concatenate([rng.uniform(0.3, 0.7, 2), rng.uniform(0.4, 0.7, 1)])
        got = np.asarray(jac(jnp.asarray(q)))

        def central(h: float, q: np.ndarray = q) -> np.ndarray:
            return np.stack(
                [
                    (np.asarray(f(q + h * e)) - np.asarray(f(q - h * e))) / (2 * h)
                    for e in np.eye(3)
                ],
                axis=-1,
            )

        fd = central(1e-6)
        # Away from kinks: where two step sizes agree (a tie between closest features
        # would change the derivative inside the wider step).
        smooth = np.abs(fd - central(1e-5)).max(axis=1) < 1e-6
        np.testing.assert_allclose(got[smooth], fd[smooth], atol=1e-7, rtol=1e-6)
        checked += int(smooth.sum())
    assert checked >= 0.9 * 4 * len(pairs(robot))
    # The values the traced function gives are the ones cablecap.clearances gives.
    assert np.allclose(
        np.asarray(f(jnp.asarray(q))), cablecap.clearances(robot, q).values, atol=1e-14
    )


def test_pulley_run_is_checked_from_its_tangent_point() -> None:
    """A cable over a pulley: its segment starts where the straight run leaves the pulley
    (the point at the pulley's radius from its centre, perpendicular to the run)."""
    inertia = ((0.0, 0.0, 0.0),) * 3
    mass = Link("mass", "T_XYZ", mass=1.0, inertia=inertia)
    pulley = cablecap.Pulley((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0.05)
    wall = HalfSpace((-0.06, 0.0, 0.0), (1.0, 0.0, 0.0))
    robot = Robot(
        "pulley",
        (mass,),
        (Cable("p", (Attachment(1, (0.0, 0.0, 0.0)),), pulley=pulley),),
        obstacles=(wall,),
    )
    (pair,) = pairs(robot)
    assert pair.kind == "cable-obstacle"
    q = np.array([0.6, 0.0, 0.3])
    # Tangent point: on the circle of centre (0.05, 0, 1) of radius 0.05 in the xz plane.
    got = float(cablecap.clearance(robot, q))
    centre, target = np.array([0.05, 1.0]), np.array([0.6, 0.3])
    d = target - centre
    dist = np.linalg.norm(d)
    # The cable runs down from the entry point (angle pi), wrapping counterclockwise.
    ang = np.arctan2(d[1], d[0]) - np.arccos(0.05 / dist)
    tangent_x = centre[0] + 0.05 * np.cos(ang)
    assert got == pytest.approx(min(tangent_x, 0.6) + 0.06, abs=1e-12)


# ------------------------------------------------------------------ model files


def test_toml_round_trip_of_every_shape_and_diameter(tmp_path: Path) -> None:
    link_shapes = tuple(v for k, v in SHAPES.items() if k != "half_space")
    robot = spatial(
        link_shapes + (Box((0, 0, 0), (0.1, 0.1, 0.1)),),
        (SHAPES["half_space"], OBSTACLES[0]),
        0.0035,
    )
    back = cablecap.load(cablecap.save(robot, tmp_path / "r.toml"))
    assert back == robot
    assert back.cables[0].diameter == 0.0035 and back.links[0].shapes == robot.links[0].shapes
    # A cable without a diameter writes none.
    plain = cablecap.robots.paper_spatial()
    assert "diameter" not in cablecap.modelfile.dumps(plain)
    assert "obstacles" not in cablecap.modelfile.dumps(plain)


def test_load_mesh(tmp_path: Path) -> None:
    trimesh = pytest.importorskip("trimesh")
    stl = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.2, 0.4, 0.6)).export(stl)
    mesh = cablecap.load_mesh(stl)
    assert len(mesh.vertices) == 8
    assert float(signed_distance(mesh, np.zeros(3))) == pytest.approx(-0.1)
    obj = tmp_path / "ring.obj"
    trimesh.creation.annulus(r_min=0.1, r_max=0.2, height=0.1).export(obj)
    with pytest.raises(ModelError, match="not convex; pass convex_hull=True"):
        cablecap.load_mesh(obj)
    hull = cablecap.load_mesh(obj, convex_hull=True)
    assert float(signed_distance(hull, np.zeros(3))) < 0  # the hole is filled
    with pytest.raises(ModelError, match="does not exist"):
        cablecap.load_mesh(tmp_path / "missing.stl")
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(ModelError, match="is empty"):
        cablecap.load_mesh(tmp_path / "empty.stl")
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    with pytest.raises(ModelError, match="junk.obj"):
        cablecap.load_mesh(tmp_path / "junk.obj")


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (
            lambda: Cable(
                "c", (Attachment(0, (0, 0, 0)), Attachment(1, (0, 0, 0))), diameter=-0.001
            ),
            "diameter must be >= 0",
        ),
        (lambda: Sphere((0, 0, 0), -0.1), "Sphere radius: must be positive"),
        (lambda: Sphere((0, 0, 0), 0.0), "Sphere radius: must be positive"),
        (lambda: Capsule((0, 0, 0), (0, 0, 1), -1.0), "Capsule radius"),
        (lambda: Capsule((0, 0, 0), (0, 0, 0), 0.1), "Capsule: its axis ends a and b coincide"),
        (lambda: Cylinder((1, 2, 3), (1, 2, 3), 0.1), "Cylinder: its axis ends a and b coincide"),
        (lambda: Cylinder((0, 0, 0), (0, 0, 1), float("nan")), "Cylinder radius"),
        (lambda: Box((0, 0, 0), (0.1, 0.0, 0.1)), "every edge length must be positive"),
        (lambda: Box((0, 0, 0), (0.1, -0.1, 0.1)), "every edge length must be positive"),
        (lambda: Box((0, 0, 0), (1, 1, 1), ((2, 0, 0), (0, 1, 0), (0, 0, 1))), "not orthonormal"),
        (lambda: Box((0, 0, 0), (1, 1, 1), ((-1, 0, 0), (0, 1, 0), (0, 0, 1))), "reflection"),
        (lambda: Box((0, 0, 0), (1, 1, 1), ((1, 0), (0, 1))), "3x3"),
        (lambda: HalfSpace((0, 0, 0), (0, 0, 0)), "HalfSpace normal: must be non-zero"),
        (lambda: ConvexMesh(((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0))), "span no volume"),
        (lambda: ConvexMesh(((0, 0, 0), (1, 0, 0), (0, 1, 0))), "at least 4"),
        (
            lambda: ConvexMesh(((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (0.1, 0.1, 0.1))),
            "not vertices of their convex hull",
        ),
        (
            lambda: crossing_robot(shapes=(HalfSpace((0, 0, 0), (0, 0, 1)),)),
            "only an obstacle can be",
        ),
        (lambda: crossing_robot(shapes=("box",)), "shape 0 is not a shape"),
        (
            lambda: dataclasses.replace(
                crossing_robot(), obstacles=(Sphere((1.0, 0.0, 0.05), 0.1),)
            ),
            r"obstacle 0 \(Sphere\) contains cable 'b''s base anchor",
        ),
        (
            lambda: dataclasses.replace(
                crossing_robot(), obstacles=(HalfSpace((0, 0, 0.5), (0, 0, 1)),)
            ),
            "contains cable 'a''s base anchor",
        ),
    ],
)
def test_bad_input_is_refused(make, match: str) -> None:
    with pytest.raises(ModelError, match=match):
        make()


def test_an_anchor_on_an_obstacle_surface_is_allowed_and_attached() -> None:
    wall = HalfSpace((-0.0, 0.0, 0.0), (1.0, 0.0, 0.0))  # cable a's anchor is on it
    robot = dataclasses.replace(crossing_robot(), obstacles=(wall,))
    kinds = {(p.a.owner, p.kind): p for p in pairs(robot)}
    assert ("a", "cable-obstacle") in kinds
    got = cablecap.clearances(robot, np.array([0.5, 0.2, 0.5]))
    assert np.all(got.values > 0)


def test_unsupported_shape_pair_is_refused() -> None:
    robot = spatial(
        (Cylinder((0, 0, -0.05), (0, 0, 0.05), 0.1),), (Box((0.5, 0.5, 0.1), (0.2, 0.2, 0.2)),)
    )
    with pytest.raises(ModelError, match="no clearance kernel for a Cylinder"):
        cablecap.clearance(robot, np.zeros(6))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[[obstacles]]\ntype = "cone"\n', "obstacle 0: type must be one of"),
        (
            '[[obstacles]]\ntype = "sphere"\ncenter = [0, 0, 3]\nradius = -1.0\n',
            r"toml:\d+: obstacle 0: Sphere radius",
        ),
        (
            '[[obstacles]]\ntype = "box"\ncenter = [0, 0, 3]\nsize = [1, 1, 1]\n'
            "rotaton = [[1, 0, 0]]\n",
            "did you mean 'rotation'",
        ),
        (
            '[[obstacles]]\ntype = "half_space"\npoint = [0, 0, 0]\n',
            "missing required key 'normal'",
        ),
        (
            '[[obstacles]]\ntype = "half_space"\npoint = [0, 0, 0.5]\nnormal = [0, 0, 1]\n',
            "contains cable 'a''s base anchor",
        ),
    ],
)
def test_bad_toml_shapes(tmp_path: Path, text: str, match: str) -> None:
    good = cablecap.modelfile.dumps(crossing_robot())
    path = tmp_path / "bad.toml"
    path.write_text(good + "\n" + text)
    with pytest.raises(LoadError, match=match):
        cablecap.load(path)


def test_bad_toml_cable_diameter(tmp_path: Path) -> None:
    good = cablecap.modelfile.dumps(crossing_robot())
    path = tmp_path / "bad.toml"
    path.write_text(good.replace("diameter = 0.01", "diameter = -0.01", 1))
    with pytest.raises(
        LoadError, match=r"bad.toml: cable 1 \('a'\): cable 'a': diameter must be >= 0"
    ):
        cablecap.load(path)


def test_cli_convert_keeps_the_geometry(tmp_path: Path) -> None:
    """``cablecap convert`` goes through :func:`cablecap.save`: shapes, obstacles and
    diameters survive it."""
    from typer.testing import CliRunner

    from cablecap.cli import app

    robot = spatial((PLATFORM,), OBSTACLES)
    src = cablecap.save(robot, tmp_path / "a.toml")
    result = CliRunner().invoke(app, ["convert", str(src), str(tmp_path / "b.toml")])
    assert result.exit_code == 0, result.output
    assert cablecap.load(tmp_path / "b.toml") == robot


def test_polytope_pairs_match_box_box() -> None:
    """A box given as a ConvexMesh, on the platform or as the obstacle, gives what the
    box-box kernel gives, apart and overlapping (the general polytope kernel: edges and
    vertices apart, the separating axes of faces and edge pairs overlapping)."""
    rot = tuple(map(tuple, ROT30))
    plat, obst = Box((0.0, 0.0, 0.0), (0.3, 0.2, 0.1), rot), Box((0.5, 0.5, 0.1), (0.2, 0.2, 0.2))  # type: ignore[arg-type]

    def as_mesh(box: Box) -> ConvexMesh:
        h = np.asarray(box.size) / 2
        verts = np.asarray(box.center) + g.box_corners(h) @ box.matrix.T
        return ConvexMesh(tuple(tuple(float(x) for x in v) for v in verts))

    rng = np.random.default_rng(2)
    q = np.column_stack([rng.uniform(0.3, 0.7, (16, 2)), rng.uniform(0.2, 0.5, 16)])
    want = None
    for platform, obstacle in ((plat, obst), (as_mesh(plat), obst), (plat, as_mesh(obst))):
        # The two-cable point mass: few cable pairs to compile.
        robot = dataclasses.replace(crossing_robot(shapes=(platform,)), obstacles=(obstacle,))
        k = next(i for i, p in enumerate(pairs(robot)) if p.kind == "link-obstacle")
        got = cablecap.clearances(robot, q).values[:, k]
        if want is None:
            want = got
            assert (got < 0).any() and (got > 0).any()
        else:
            np.testing.assert_allclose(got, want, atol=1e-9)


def test_multi_segment_cable_by_segment() -> None:
    """A cable base -> mass -> base has two segments: they share the mass anchor (exempt),
    and another cable crossing the second segment is flagged on that segment's pair."""
    inertia = ((0.0, 0.0, 0.0),) * 3
    mass = Link("mass", "T_XYZ", mass=1.0, inertia=inertia)
    loop = Cable(
        "loop",
        (
            Attachment(0, (0.0, 0.0, 1.0)),
            Attachment(1, (0.0, 0.0, 0.0)),
            Attachment(0, (1.0, 0.0, 1.0)),
        ),
        diameter=0.002,
    )
    # Runs along y at x = 0.75, z = 0.75: under the loop's second segment at q = (0.5, 0, 0.5).
    cross = Cable(
        "cross",
        (Attachment(0, (0.75, -1.0, 0.75)), Attachment(1, (0.25, 0.0, 0.25))),
        diameter=0.002,
    )
    robot = Robot("loop", (mass,), (loop, cross))
    names = [str(p) for p in pairs(robot)]
    assert "cable 'loop' segment 0 / cable 'loop' segment 1" not in names
    assert names == [
        "cable 'loop' segment 0 / cable 'cross' segment 0",
        "cable 'loop' segment 1 / cable 'cross' segment 0",
    ]
    got = cablecap.clearances(robot, np.array([0.5, 0.0, 0.5])).values
    # cross: (0.75, -1, 0.75) -> (0.75, 0, 0.75); loop segment 1: (0.5, 0, 0.5) -> (1, 0, 1)
    # passes through (0.75, 0, 0.75): they meet, 0 minus two radii.
    assert got[1] == pytest.approx(-0.002, abs=1e-12)
    assert got[0] == pytest.approx(
        ref_segment_segment(
            np.array([0, 0, 1.0]),
            np.array([0.5, 0, 0.5]),
            np.array([0.75, -1, 0.75]),
            np.array([0.75, 0, 0.75]),
        )
        - 0.002,
        abs=1e-9,
    )
