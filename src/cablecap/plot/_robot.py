"""The robot at one pose: frame anchors, links and their shapes, cables, obstacles, with
the pair closest to interfering (:func:`cablecap.clearances`) highlighted."""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._design_space import planar_axes
from ..interference import Part, Placement, clearances, placement
from ..model import Robot
from ..shapes import Box, Capsule, ConvexMesh, Cylinder, HalfSpace, Shape, Sphere
from ._style import figure_of, pose_text

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Colours: cables, the closest pair, link shapes, obstacles, a link drawn by its anchors.
CABLE_COLOR = "C0"
CLOSEST_COLOR = "#d62728"
SHAPE_COLOR = "0.55"
OBSTACLE_COLOR = "#a0785a"
PLATFORM_COLOR = "#9ecae1"

#: Points on a round shape's outline (its convex hull is drawn).
_ROUND = 32


def _circle(centre: np.ndarray, axis: np.ndarray, radius: float) -> np.ndarray:
    """``_ROUND`` points ``(n, 3)`` of the circle about ``axis`` through ``centre``."""
    axis = axis / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = np.linspace(0.0, 2 * np.pi, _ROUND, endpoint=False)[:, None]
    return centre + radius * (np.cos(t) * e1 + np.sin(t) * e2)


def _ball(centre: np.ndarray, radius: float) -> np.ndarray:
    """Points ``(n, 3)`` spread over a sphere (a Fibonacci lattice)."""
    k = np.arange(4 * _ROUND) + 0.5
    z = 1 - 2 * k / k.size
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z**2)
    return centre + radius * np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def outline(shape: Shape) -> np.ndarray:
    """Points ``(n, 3)`` of a bounded convex shape, in its own frame, whose convex hull
    is the shape (exactly for boxes and meshes, inscribed polygons for round ones)."""
    if isinstance(shape, Sphere):
        return _ball(np.asarray(shape.center), shape.radius)
    if isinstance(shape, Capsule):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        # Each end's outer half (the inner halves are inside), and the rim circles.
        ends = [(a, b - a), (b, a - b)]
        parts = []
        for centre, inward in ends:
            ball = _ball(centre, shape.radius)
            parts += [ball[(ball - centre) @ inward <= 0], _circle(centre, inward, shape.radius)]
        return np.concatenate(parts)
    if isinstance(shape, Cylinder):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        return np.concatenate([_circle(a, b - a, shape.radius), _circle(b, b - a, shape.radius)])
    if isinstance(shape, Box):
        signs = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3, indexing="ij")).reshape(3, -1).T
        return np.asarray(shape.center) + (signs * np.asarray(shape.size)) @ shape.matrix.T
    if isinstance(shape, ConvexMesh):
        return np.asarray(shape.vertices)
    raise TypeError(f"no outline for {type(shape).__name__}")


def _half_space(shape: HalfSpace, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The corners ``(n, 3)`` of the part of the box [lo, hi] behind the plane: the box's
    corners on the solid side and where its edges cross the plane."""
    p, n = np.asarray(shape.point), np.asarray(shape.normal) / np.linalg.norm(shape.normal)
    signs = np.array(np.meshgrid(*[[0, 1]] * 3, indexing="ij")).reshape(3, -1).T
    corners = lo + signs * (hi - lo)
    side = (corners - p) @ n
    out = [corners[side <= 0]]
    for i in range(8):
        for j in range(i + 1, 8):
            if np.sum(signs[i] != signs[j]) == 1 and side[i] * side[j] < 0:
                t = side[i] / (side[i] - side[j])
                out.append(corners[i] + t * (corners[j] - corners[i])[None])
    return np.concatenate(out)


def _hull_faces(points: np.ndarray, plane: list[int]) -> list[np.ndarray]:
    """The convex hull of ``points (n, 3)``: its triangles ``(3, 3)`` in 3-D, or its
    outline polygon ``(k, 2)`` projected on the two axes of ``plane``."""
    from scipy.spatial import ConvexHull, QhullError

    pts = points[:, plane]
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        if len(plane) == 2:  # a segment or a point in the drawing's plane
            return []
        # Flat in space (a platform's attachments in one plane): its polygon in that plane.
        centre = pts.mean(axis=0)
        _, sv, vt = np.linalg.svd(pts - centre)
        if sv.size < 2 or sv[1] <= 1e-9 * max(sv[0], 1e-300):
            return []
        flat = (pts - centre) @ vt[:2].T
        try:
            ring = ConvexHull(flat).vertices
        except (QhullError, ValueError):
            return []
        return [pts[ring]]
    if len(plane) == 3:
        return [pts[s] for s in hull.simplices]
    return [pts[hull.vertices]]


def _bodies(robot: Robot, where: Placement) -> list[tuple[Part, np.ndarray]]:
    """Every link shape and bounded obstacle as world points ``(n, 3)`` of its outline;
    a link without shapes by its cables' attachments on it (number -1), where it has 3 or
    more."""
    out: list[tuple[Part, np.ndarray]] = []
    for k, lk in enumerate(robot.links, start=1):
        if not lk.shapes:
            local = [loc for path in robot.attachment_points() for j, loc in path if j == k]
            if len(local) >= 3:
                world = where.origins[k] + np.asarray(local) @ where.rotations[k].T
                out.append((Part("shape", lk.name, -1), world))
        for number, sh in enumerate(lk.shapes):
            world = where.origins[k] + outline(sh) @ where.rotations[k].T
            out.append((Part("shape", lk.name, number), world))
    for number, ob in enumerate(robot.obstacles):
        if not isinstance(ob, HalfSpace):
            out.append((Part("obstacle", "", number), outline(ob)))
    return out


def robot(
    robot: Robot,
    q: ArrayLike,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    deg: bool = True,
) -> Axes:
    """The robot at pose ``q (d,)``: cables (straight segments, a pulley's run from its
    tangent point), base anchors, links (joint frame to the far end of a uniform rod
    through the centre of mass) and their collision shapes, obstacles (a floor or wall
    drawn as the part of the scene's box behind it), and the pair closest to interfering
    in red with its clearance (:func:`cablecap.clearances`) in the title.

    A robot whose joints all turn about one axis is drawn in its plane of motion on 2-D
    axes, any other in 3-D (a given ``ax`` must then be a 3-D one). Axes in m.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    where = placement(robot, q)
    plane = planar_axes(robot)
    picks = ["xyz".index(a) for a in plane]
    if ax is None:
        fig = plt.figure(figsize=(6.4, 6.0), layout="constrained")
        ax = fig.add_subplot(projection="3d") if len(picks) == 3 else fig.add_subplot()
    drawn: Any = ax  # 2-D or 3-D axes
    got = clearances(robot, np.asarray(q, dtype=float))
    closest: tuple[Part, ...] = ()
    label = "no pair can interfere"
    index = int(got.worst()) if got.pairs else -1
    if index >= 0:
        pair = got.pairs[index]
        closest = (pair.a, pair.b)
        value = float(got.clearance)
        verdict = "interferes" if value < 0 else "clearance"
        label = f"closest pair: {pair}, {verdict} {value:.3g} m"

    bodies = _bodies(robot, where)
    anchors = np.array([pts[0][1] for pts in robot.attachment_points() if pts[0][0] == 0])
    scene = [where.segments.reshape(-1, 3), where.origins] + [p for _, p in bodies]
    every = np.concatenate(scene)
    lo, hi = every.min(axis=0), every.max(axis=0)
    pad = 0.1 * max(float(np.max(hi - lo)), 0.1)
    lo, hi = lo - pad, hi + pad

    drawn_kinds: set[str] = set()

    def draw(points: np.ndarray, color: str, alpha: float, kind: str) -> None:
        faces = _hull_faces(points, picks)
        if not faces:
            return
        drawn_kinds.add(kind)
        if len(picks) == 3:
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            drawn.add_collection3d(
                Poly3DCollection(faces, facecolor=color, edgecolor="none", alpha=alpha)
            )
        else:
            ax.add_collection(PolyCollection(faces, facecolor=color, edgecolor=color, alpha=alpha))

    for number, ob in enumerate(robot.obstacles):
        if isinstance(ob, HalfSpace):
            hit = Part("obstacle", "", number) in closest
            color = CLOSEST_COLOR if hit else OBSTACLE_COLOR
            draw(_half_space(ob, lo, hi), color, 0.15, "obstacle")
    base = {"obstacle": OBSTACLE_COLOR, "shape": SHAPE_COLOR, "anchors": PLATFORM_COLOR}
    for part, points in bodies:
        kind = "anchors" if part.number < 0 else part.kind
        draw(points, CLOSEST_COLOR if part in closest else base[kind], 0.35, kind)
    for k, lk in enumerate(robot.links, start=1):
        far = where.origins[k] + where.rotations[k] @ (2 * np.asarray(lk.com))
        rod = np.stack([where.origins[k], far])
        ax.plot(*rod[:, picks].T, color="k", lw=3, alpha=0.5)
    for part, seg in zip(where.parts, where.segments, strict=True):
        hit = part in closest
        ax.plot(
            *seg[:, picks].T,
            color=CLOSEST_COLOR if hit else CABLE_COLOR,
            lw=2.2 if hit else 1.2,
        )
    if anchors.size:
        drawn.scatter(*anchors[:, picks].T, color="k", marker="^", s=24, zorder=3)

    for axis, a in zip(("x", "y", "z"), plane, strict=False):
        getattr(ax, f"set_{axis}label")(f"{a} [m]")
    if len(picks) == 3:
        drawn.set_xlim(lo[0], hi[0])
        drawn.set_ylim(lo[1], hi[1])
        drawn.set_zlim(lo[2], hi[2])
        drawn.set_box_aspect(tuple(hi - lo))
    else:
        ax.set_xlim(lo[picks[0]], hi[picks[0]])
        ax.set_ylim(lo[picks[1]], hi[picks[1]])
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
    handles: list[Any] = [
        Line2D([], [], color=CABLE_COLOR, lw=1.2, label="cable"),
        Line2D([], [], color="k", marker="^", ls="none", label="base anchor"),
        Line2D([], [], color="k", lw=3, alpha=0.5, label="link: rod to 2x its CoM"),
    ]
    texts = {"shape": "link shape", "anchors": "link by its anchors", "obstacle": "obstacle"}
    handles += [
        Patch(color=base[kind], alpha=0.35, label=text)
        for kind, text in texts.items()
        if kind in drawn_kinds
    ]
    if index >= 0:
        handles.append(Line2D([], [], color=CLOSEST_COLOR, lw=2.2, label="closest pair"))
    figure_of(ax).legend(handles=handles, loc="outside lower center", ncol=3, fontsize="small")
    where_text = "" if len(picks) == 3 else f" ({plane[0]}-{plane[1]} plane of motion)"
    lines = [f"{robot.name}{where_text}"]
    lines += textwrap.wrap(f"at {pose_text(robot, q, deg)}", 56)
    lines += textwrap.wrap(label, 64)
    ax.set_title(title if title is not None else "\n".join(lines), fontsize="medium")
    return ax
