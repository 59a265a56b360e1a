"""Swivelling base pulleys (CASPR's ``base_rotating_pulley``): cable lengths and L.

The oracle is a brute-force construction written here: the pulley circle is built in 3-D
(its plane through the swivel axis and the next attachment, its centre one radius from the
entry point), the tangent point is found by scanning the circle for a sign change of
n . (b - p) (the outward normal against the direction to the attachment) with the
straight run leaving forwards, refined by Brent's method; the length is the wrapped arc
plus the straight run. L is checked against central differences of the engine's lengths.
Robots: a point mass on four tilted pulleys written here, SpiderBot_UR3_Test's screw-drum
pulleys (read as fixed-outlet pulleys) and SpiderBot_UR3's pulleys (its platform alone:
the arm's joints are actuated, see ``test_hybrid.py``) from ``../shared/caspr-more``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import defusedxml.ElementTree as DET
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import cablecap
from cablecap import Attachment, Cable, Link, ModelError, Pulley, Robot
from cablecap.caspr import CasprWarning
from cablecap.modelfile import load, save
from cablecap.multibody import cable_jacobian

MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"

#: Poses per engine call (see :func:`engine`).
ROWS = 64


def brute_force_length(pulley: Pulley, b: np.ndarray) -> float:
    """Wrapped arc + straight run from the pulley's entry point to ``b`` (world), by a
    scan of the pulley circle; NaN where ``b`` is on the axis or inside the circle."""
    f = np.asarray(pulley.location)
    a = np.asarray(pulley.axis) / np.linalg.norm(pulley.axis)
    r = pulley.radius
    d = b - f
    perp = d - (d @ a) * a
    if np.linalg.norm(perp) < 1e-9:
        return float("nan")
    u = perp / np.linalg.norm(perp)
    c = f + r * u  # the centre: one radius from the entry point, towards b

    def point(t: float) -> np.ndarray:  # t = 0 at the entry point, the cable moving along a
        return np.asarray(c - r * np.cos(t) * u + r * np.sin(t) * a)

    def normal_gap(t: float) -> float:
        p = point(t)
        return float((p - c) @ (b - p)) / r

    def forwards(t: float) -> float:
        p = point(t)
        return float((np.sin(t) * u + np.cos(t) * a) @ (b - p))

    if np.linalg.norm(b - c) <= r:
        return float("nan")
    grid = np.linspace(0.0, 2.0 * np.pi, 4001)
    ring = c - r * np.cos(grid)[:, None] * u + r * np.sin(grid)[:, None] * a
    gaps = np.einsum("ij,ij->i", ring - c, b - ring) / r  # normal_gap on the whole grid
    for k in np.flatnonzero(np.sign(gaps[:-1]) != np.sign(gaps[1:])):
        t = brentq(normal_gap, grid[k], grid[k + 1], xtol=1e-15, rtol=1e-15)
        if forwards(t) > 0:
            return float(r * t + np.linalg.norm(b - point(t)))
    raise AssertionError("no tangent point found")


def world_point(robot: Robot, q: np.ndarray, link: int, local: np.ndarray) -> np.ndarray:
    """World position of a point of a one-link T_XYZ / SPATIAL_EULER_XYZ robot (the XYZ
    Euler angles of CASPR: R = Rx(a) Ry(b) Rz(c)), written here."""
    if link == 0:
        return local
    x = np.asarray(q[:3])
    if robot.dof == 3:
        return np.asarray(x + local)
    a, b, c = q[3:6]
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return np.asarray(x + rx @ ry @ rz @ local)


def oracle_lengths(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Every cable's length (one pulley and one attachment each, or two points)."""
    out = []
    for cable, path in zip(robot.cables, robot.attachment_points(), strict=True):
        pts = [world_point(robot, q, k, np.asarray(loc)) for k, loc in path]
        total = sum(float(np.linalg.norm(p1 - p0)) for p0, p1 in zip(pts, pts[1:], strict=False))
        if cable.pulley is not None:
            total += brute_force_length(cable.pulley, pts[0])
        out.append(total)
    return np.array(out)


def engine(robot: Robot, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The engine's lengths ``(n, m)`` and L ``(n, m, d)`` at poses ``q (n, d)``, by
    :func:`cablecap.multibody.cable_jacobian` run eagerly: no compilation (M and the
    Christoffel symbols, which :func:`cablecap.dynamics` compiles too, are not needed)."""
    n = len(q)
    assert n <= ROWS
    # One batch size for every call: JAX compiles each eager operation once per shape.
    padded = np.concatenate([q, np.repeat(q[:1], ROWS - n, axis=0)])
    with jax.enable_x64(True):
        lengths, rows = cable_jacobian(robot, [jnp.asarray(col) for col in padded.T])
        shape = (ROWS,)
        out_l = np.stack([np.broadcast_to(np.asarray(v), shape) for v in lengths], axis=-1)
        out_j = np.stack(
            [np.stack([np.broadcast_to(np.asarray(v), shape) for v in r], -1) for r in rows], 1
        )
    return out_l[:n], out_j[:n]


def check_against_construction(robot: Robot, q: np.ndarray, h: float = 1e-6) -> None:
    """Lengths as the construction and L as central differences of the engine's lengths,
    at every pose of ``q (n, d)``, in one engine call."""
    n, d = q.shape
    steps = h * np.eye(d)
    poses = np.concatenate(
        [q, (q[:, None] + steps).reshape(-1, d), (q[:, None] - steps).reshape(-1, d)]
    )
    lengths, jac = engine(robot, poses)
    plus = lengths[n : n + n * d].reshape(n, d, -1)
    minus = lengths[n + n * d :].reshape(n, d, -1)
    for k in range(n):
        assert lengths[k] == pytest.approx(oracle_lengths(robot, q[k]), rel=0, abs=1e-10)
        assert np.all(np.isfinite(jac[k]))
        np.testing.assert_allclose(jac[k], ((plus[k] - minus[k]) / (2 * h)).T, atol=1e-7)


def four_pulley_robot() -> Robot:
    """A point mass (T_XYZ) hung from four pulleys at the top corners of a 1 m cube, their
    swivel axes tilted off the vertical, plus one plain cable from below."""
    corners = ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 1.0))
    axes = ((0.2, 0.1, 1.0), (-0.1, 0.3, 2.0), (0.0, 0.0, 1.0), (0.3, -0.2, 0.5))
    cables = [
        Cable(
            f"p{i}",
            (Attachment(1, (0.02 * (i - 1.5), 0.01, 0.03)),),
            1.0,
            100.0,
            Pulley(corner, axis, 0.03 + 0.01 * i),
        )
        for i, (corner, axis) in enumerate(zip(corners, axes, strict=True))
    ]
    cables.append(
        Cable(
            "below", (Attachment(0, (0.5, 0.5, 0.0)), Attachment(1, (0.0, 0.0, -0.02))), 1.0, 100.0
        )
    )
    point = Link("mass", "T_XYZ", mass=2.0, inertia=((0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)))
    return Robot("four pulleys", (point,), tuple(cables))


def test_four_pulley_lengths_and_jacobian_match_the_construction() -> None:
    robot = four_pulley_robot()
    rng = np.random.default_rng(7)
    q = rng.uniform((0.2, 0.2, 0.2), (0.8, 0.8, 0.8), size=(6, 3))
    check_against_construction(robot, q)


def test_the_wrap_reaches_past_half_a_turn() -> None:
    """Under the pulley, closer to the axis than the radius, the cable wraps more than pi
    (the arc is R times the wrap angle, not R times the angle between the radii)."""
    pulley = Pulley((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 0.1)
    cable = Cable("c", (Attachment(1, (0.0, 0.0, 0.0)),), 0.0, 1.0, pulley)
    point = Link("mass", "T_XYZ", inertia=((0.01, 0, 0), (0, 0.01, 0), (0, 0, 0.01)))
    robot = Robot("under", (point,), (cable,))
    q = np.array([0.05, 0.0, 0.0])  # 0.05 from the axis, 1 m below the entry point
    got = float(engine(robot, q[None])[0][0, 0])
    want = brute_force_length(pulley, q)
    assert got == pytest.approx(want, abs=1e-12)
    straight = np.sqrt(0.05**2 + 1.0**2 - 0.1**2)  # from the centre (-0.05 off b) to b
    assert got - straight > np.pi * 0.1  # more than half the circumference wrapped


def test_degenerate_pulley_poses_are_nan() -> None:
    """On the swivel axis the pulley's plane is undefined; inside its circle there is no
    tangent: both poses get NaN rows, like a zero-length cable, and the others stay finite."""
    robot = four_pulley_robot()
    on_axis = np.array(robot.cables[2].pulley.location) - np.array([0.0, 0.0, 0.5])  # type: ignore[union-attr]
    on_axis -= np.array(robot.cables[2].attachments[0].location)
    p0 = robot.cables[0].pulley
    assert p0 is not None
    # Just beside the entry point, within the radius of the centre.
    inside = np.array(p0.location) + np.array([0.01, 0.0, -0.005])
    inside -= np.array(robot.cables[0].attachments[0].location)
    _, jac = engine(robot, np.stack([on_axis, inside]))
    assert np.all(np.isnan(jac[0, 2])) and np.all(np.isfinite(np.delete(jac[0], 2, axis=0)))
    assert np.all(np.isnan(jac[1, 0])) and np.all(np.isfinite(jac[1, 1:]))


def test_pulley_model_validation_and_toml_round_trip(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="pulley radius: must be positive"):
        Pulley((0, 0, 0), (0, 0, 1), 0.0)
    with pytest.raises(ModelError, match="pulley axis: must be non-zero"):
        Pulley((0, 0, 0), (0, 0, 0), 0.1)
    with pytest.raises(ModelError, match="needs at least 2 attachments"):
        Cable("c", (Attachment(1, (0, 0, 0)),), 0.0, 1.0)
    robot = four_pulley_robot()
    path = save(robot, tmp_path / "pulleys.toml")
    assert "pulley = { location = " in path.read_text()
    assert load(path) == robot
    assert robot.with_force_bounds(0.0, 5.0).cables[0].pulley == robot.cables[0].pulley


def _spiderbot_pulleys(cables_file: Path, set_id: str) -> list[tuple[Pulley, np.ndarray]]:
    """Each cable's pulley and platform attachment, read from the XML here."""
    root = DET.parse(cables_file, forbid_dtd=False).getroot()
    (cs,) = [c for c in root.findall("cable_set") if c.get("id") == set_id]

    def vec(el: object, tag: str) -> tuple[float, float, float]:
        x, y, z = (float(v) for v in el.find(tag).text.split())  # type: ignore[attr-defined]
        return (x, y, z)

    out = []
    for cable in cs:
        atts = cable.find("attachments")
        pul = atts[0]
        if pul.tag == "base_rotating_pulley":
            pulley = Pulley(
                vec(pul, "fixed_location"),
                vec(pul, "cable_entry_vector"),
                float(pul.find("pulley_radius").text),
            )
        else:
            pulley = Pulley(
                vec(pul, "constant_winch_point"),
                vec(pul, "cable_pulley_entry_vector"),
                float(pul.find("pulley_radius").text),
            )
        out.append((pulley, np.array(vec(atts[1], "location"))))
    return out


@pytest.mark.skipif(not MORE.is_dir(), reason=f"no {MORE}")
def test_spiderbot_ur3_test_screw_pulleys() -> None:
    """SpiderBot_UR3_Test (a 6-DoF platform on 9 screw-drum pulleys) loads with a warning,
    its pulleys as in the file, lengths and L as the construction at the initial pose and
    at random ones."""
    bodies = MORE / "HCDM" / "SpiderBot_UR3_Test" / "SpiderBot_UR3_Test_bodies.xml"
    with pytest.warns(CasprWarning, match="travel along winch_vector"):
        robot = load(bodies)
    expected = _spiderbot_pulleys(bodies.with_name("SpiderBot_UR3_Test_cables.xml"), "CUcablerobot")
    assert [c.pulley for c in robot.cables] == [p for p, _ in expected]
    q0 = cablecap.caspr.initial_pose(bodies)
    rng = np.random.default_rng(3)
    q = np.concatenate(
        [q0[None], q0 + rng.uniform(-1, 1, (2, 6)) * np.array([0.3, 0.3, 0.3, 0.1, 0.1, 0.1])]
    )
    check_against_construction(robot, q)


@pytest.mark.skipif(not MORE.is_dir(), reason=f"no {MORE}")
def test_spiderbot_ur3_pulley_set_lengths() -> None:
    """SpiderBot_UR3's ``CUcablerobot`` pulleys (base_rotating_pulley), on its platform
    alone (the arm's joints are actuated, beside the point here): lengths and L."""
    cables_file = MORE / "HCDM" / "SpiderBot_UR3" / "SpiderBot_UR3_cables.xml"
    pairs = _spiderbot_pulleys(cables_file, "CUcablerobot")
    cables = tuple(
        Cable(f"c{i}", (Attachment(1, tuple(b)),), 1.0, 500.0, p)  # type: ignore[arg-type]
        for i, (p, b) in enumerate(pairs)
    )
    platform = Link("platform", "SPATIAL_EULER_XYZ", mass=5.0, inertia=np.eye(3).tolist())  # type: ignore[arg-type]
    robot = Robot("SpiderBot_UR3 platform", (platform,), cables)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q0 = cablecap.caspr.initial_pose(cables_file.with_name("SpiderBot_UR3_bodies.xml"))[:6]
    q = np.stack([q0, q0 + np.array([0.2, -0.3, 0.25, 0.05, -0.08, 0.1])])
    check_against_construction(robot, q)
