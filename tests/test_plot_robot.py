"""The robot drawn at a pose (:func:`cablecap.plot.robot`, ``cablecap pose --figure``)
and the placement it draws (:func:`cablecap.interference.placement`): segments against
the cable lengths, outlines against the shapes' own geometry, the highlighted pair
against :func:`cablecap.clearances`."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from typer.testing import CliRunner

import cablecap
from cablecap import plot, robots
from cablecap.cli import app
from cablecap.interference import placement
from cablecap.plot._robot import CLOSEST_COLOR, _half_space, outline
from cablecap.shapes import Box, Capsule, Cylinder, HalfSpace, Sphere

Q_SPATIAL = np.array([0.45, 0.55, 0.5, 0.1, -0.2, 0.3])


def boxed() -> cablecap.Robot:
    """The spatial robot with a box platform, a floor and a ball in the way."""
    base = robots.paper_spatial()
    link = dataclasses.replace(base.links[0], shapes=(Box((0, 0, 0), (0.2, 0.2, 0.1)),))
    floor = HalfSpace((0.0, 0.0, -0.05), (0.0, 0.0, 1.0))
    return dataclasses.replace(
        base, links=(link,), obstacles=(floor, Sphere((0.8, 0.3, 0.4), 0.08))
    )


def test_placement_segments_have_the_cable_lengths() -> None:
    robot = robots.paper_spatial()
    where = placement(robot, Q_SPATIAL)
    assert where.segments.shape == (robot.n_cables, 2, 3)
    lengths = np.linalg.norm(where.segments[:, 1] - where.segments[:, 0], axis=-1)
    np.testing.assert_allclose(lengths, cablecap.cable_lengths(robot, Q_SPATIAL), rtol=1e-13)
    # The platform's frame: its origin is the pose's position.
    np.testing.assert_allclose(where.origins[1], Q_SPATIAL[:3], atol=1e-15)
    r = where.rotations[1]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    with pytest.raises(cablecap.InputError, match="one pose"):
        placement(robot, np.zeros((2, 6)))


@pytest.mark.parametrize(
    "shape",
    [
        Box((0.1, -0.2, 0.3), (0.2, 0.4, 0.6), rotation=((0, -1, 0), (1, 0, 0), (0, 0, 1))),
        Sphere((0.0, 0.1, 0.2), 0.3),
        Capsule((0.0, 0.0, 0.0), (0.0, 0.5, 0.0), 0.1),
        Cylinder((0.0, 0.0, 0.0), (0.3, 0.0, 0.0), 0.2),
    ],
)
def test_outline_lies_on_the_shape(shape) -> None:
    """Every outline point on the surface (signed distance 0); the hull's volume close to
    the shape's own (inscribed polygons for round shapes)."""
    pts = outline(shape)
    sd = cablecap.shapes.signed_distance(shape, pts)
    np.testing.assert_allclose(sd, 0.0, atol=1e-12)
    volume = ConvexHull(pts).volume
    if isinstance(shape, Box):
        exact = float(np.prod(shape.size))
    elif isinstance(shape, Sphere):
        exact = 4 / 3 * np.pi * shape.radius**3
    elif isinstance(shape, Capsule):
        length = np.linalg.norm(np.subtract(shape.b, shape.a))
        exact = np.pi * shape.radius**2 * length + 4 / 3 * np.pi * shape.radius**3
    else:
        length = np.linalg.norm(np.subtract(shape.b, shape.a))
        exact = np.pi * shape.radius**2 * length
    assert volume == pytest.approx(exact, rel=0.05 if not isinstance(shape, Box) else 1e-12)


def test_half_space_part_of_the_box() -> None:
    """A tilted wall cut out of the unit box: every corner on the solid side, the polygon
    reaching the plane, and its volume that of the solid part (by sampling)."""
    wall = HalfSpace((0.5, 0.5, 0.5), (1.0, 1.0, 0.0))
    lo, hi = np.zeros(3), np.ones(3)
    pts = _half_space(wall, lo, hi)
    n = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    side = (pts - 0.5) @ n
    assert np.all(side <= 1e-12) and np.isclose(side.max(), 0.0)
    assert ConvexHull(pts).volume == pytest.approx(0.5, abs=1e-12)


def test_robot_draws_every_part_and_highlights_the_closest_pair() -> None:
    robot = boxed()
    ax = plot.robot(robot, Q_SPATIAL)
    assert ax.name == "3d"
    got = cablecap.clearances(robot, Q_SPATIAL)
    worst = got.pairs[int(got.worst())]
    title = " ".join(ax.get_title().split())  # wrapped lines joined
    assert f"clearance {float(got.clearance):.3g} m" in title and str(worst) in title
    assert "x = 0.45 m" in title and f"c = {np.round(np.rad2deg(0.3), 4):g} deg" in title
    red = [ln for ln in ax.get_lines() if ln.get_color() == CLOSEST_COLOR]
    where = placement(robot, Q_SPATIAL)
    segments = [p for p in (worst.a, worst.b) if p.kind == "segment"]
    assert len(red) == len(segments)
    for line, part in zip(red, segments, strict=True):
        k = where.parts.index(part)
        xs, ys, zs = line.get_data_3d()
        np.testing.assert_allclose(np.stack([xs, ys, zs], axis=1), where.segments[k])
    # A line per cable segment and per link, the obstacles and the box as surfaces.
    assert len(ax.get_lines()) == len(where.segments) + len(robot.links)
    assert len(ax.collections) >= 3
    labels = [t.get_text() for t in ax.figure.legends[0].get_texts()]
    assert {"cable", "base anchor", "link shape", "obstacle", "closest pair"} <= set(labels)
    for axis in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()):
        assert axis.endswith("[m]")
    plt.close(ax.figure)


def test_planar_robot_drawn_in_its_plane() -> None:
    robot = robots.paper_planar()
    ax = plot.robot(robot, [1.0, -0.5], deg=False)
    assert ax.name != "3d" and (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "z [m]")
    assert "plane of motion" in ax.get_title() and "q1 = 1 rad" in ax.get_title()
    plt.close(ax.figure)


def test_pose_figure_written(tmp_path: Path) -> None:
    out = tmp_path / "pose.png"
    result = CliRunner().invoke(
        app,
        ["pose", "paper-spatial", "--q", "0.5,0.5,0.5,0,0,10", "--deg", "--metrics", "sw"]
        + ["--figure", str(out)],
    )
    assert result.exit_code == 0, result.output
    assert f"figure: {out}" in result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
