"""Collision shapes: what a link occupies (in the link's joint frame, the frame its
attachments use) and what the environment holds (obstacles, in the world frame).

Every shape is a frozen dataclass of tuples of floats, validated on construction (a bad
value raises :class:`~cablecap.ModelError` naming the shape and the field), so a robot
holding shapes stays hashable and is one compiled structure. Units are metres.

- :class:`Sphere` (centre, radius), :class:`Capsule` (the points within ``radius`` of the
  segment a-b), :class:`Cylinder` (a solid cylinder of axis a-b, flat ends),
  :class:`Box` (centre, full edge lengths, a rotation of its axes),
  :class:`ConvexMesh` (the convex hull of its vertices; :func:`load_mesh` reads STL/OBJ
  files), :class:`HalfSpace` (the solid behind a plane: the free side is where the
  normal points; a floor, a wall; obstacles only).

:func:`signed_distance` gives a shape's signed distance at points (negative inside);
:mod:`cablecap.interference` measures cables and links against them.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._errors import ModelError
from ._values import Vec3, check_fields, positive, vec3

__all__ = [
    "Box",
    "Capsule",
    "ConvexMesh",
    "Cylinder",
    "HalfSpace",
    "Shape",
    "Sphere",
    "load_mesh",
    "signed_distance",
]


#: How far from orthonormal (entries of R^T R - I) a Box rotation may be: a matrix typed
#: with 9-digit entries (cos 30 deg = 0.866025404) passes, a shear or a scale does not.
ROTATION_TOLERANCE = 1e-8

IDENTITY: tuple[Vec3, Vec3, Vec3] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Sphere:
    """A solid ball. ``center`` (m), ``radius`` (m, > 0)."""

    center: Vec3
    radius: float

    def __post_init__(self) -> None:
        check_fields(self, vec3, "center")
        check_fields(self, positive, "radius")


@dataclass(frozen=True)
class _Axial:
    """A shape around the segment ``a``-``b`` (m, distinct) of ``radius`` (m, > 0): the
    fields and checks :class:`Capsule` and :class:`Cylinder` share."""

    a: Vec3
    b: Vec3
    radius: float

    def __post_init__(self) -> None:
        check_fields(self, vec3, "a", "b")
        if math.dist(self.a, self.b) <= 1e-12:
            raise ModelError(
                f"{type(self).__name__}: its axis ends a and b coincide ({self.a}), a "
                "degenerate shape"
            )
        check_fields(self, positive, "radius")


@dataclass(frozen=True)
class Capsule(_Axial):
    """The points within ``radius`` (m, > 0) of the segment ``a``-``b`` (m, distinct)."""


@dataclass(frozen=True)
class Cylinder(_Axial):
    """A solid cylinder with flat ends: axis from ``a`` to ``b`` (m, distinct), ``radius``
    (m, > 0)."""


@dataclass(frozen=True)
class Box:
    """A solid box: ``center`` (m), ``size`` the full edge lengths along its own axes (m,
    each > 0), ``rotation`` the 3x3 rotation whose columns are those axes in the frame the
    box is given in (default: the frame's axes; ``None`` means identity)."""

    center: Vec3
    size: Vec3
    rotation: tuple[Vec3, Vec3, Vec3] | None = None

    def __post_init__(self) -> None:
        check_fields(self, vec3, "center")
        size = vec3(self.size, "Box size")
        if min(size) <= 0.0:
            raise ModelError(f"Box size: every edge length must be positive, got {size}")
        object.__setattr__(self, "size", size)
        if self.rotation is not None:
            try:
                rot = np.asarray(self.rotation, dtype=float)
            except (TypeError, ValueError):
                raise ModelError(
                    f"Box rotation: expected a 3x3 matrix, got {self.rotation!r}"
                ) from None
            if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
                raise ModelError(f"Box rotation: expected a finite 3x3 matrix, got {rot.tolist()}")
            err = float(np.abs(rot.T @ rot - np.eye(3)).max())
            if err > ROTATION_TOLERANCE or np.linalg.det(rot) < 0.0:
                why = "a reflection (det < 0)" if err <= ROTATION_TOLERANCE else "not orthonormal"
                raise ModelError(f"Box rotation: not a rotation matrix ({why}): {rot.tolist()}")
            object.__setattr__(self, "rotation", tuple(tuple(float(v) for v in r) for r in rot))

    @property
    def matrix(self) -> np.ndarray:
        """The rotation as a (3, 3) array (identity when ``rotation`` is None)."""
        return np.asarray(self.rotation if self.rotation is not None else IDENTITY)


@dataclass(frozen=True)
class ConvexMesh:
    """The convex hull of ``vertices`` ((n, 3), m; at least 4 not in one plane). Every
    vertex must be a vertex of the hull: a point inside it would be silently ignored by
    the geometry, so it is refused (:func:`load_mesh` builds one from a file)."""

    vertices: tuple[Vec3, ...]

    def __post_init__(self) -> None:
        try:
            v = np.asarray(self.vertices, dtype=float)
        except (TypeError, ValueError):
            raise ModelError("ConvexMesh vertices: expected an (n, 3) array of numbers") from None
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
            raise ModelError(
                f"ConvexMesh vertices: expected at least 4 finite points (n, 3), got shape "
                f"{v.shape}"
            )
        object.__setattr__(self, "vertices", tuple(vec3(x, "ConvexMesh vertex") for x in v))
        hull = _hull(self.vertices)
        if len(hull[0]) != len(v):
            raise ModelError(
                f"ConvexMesh vertices: {len(v) - len(hull[0])} of the {len(v)} points are not "
                f"vertices of their convex hull (inside it, or repeated)"
            )

    @property
    def triangles(self) -> np.ndarray:
        """The hull's boundary triangles, (F, 3, 3): corners in order, outward normal."""
        return _hull(self.vertices)[1]

    @property
    def planes(self) -> tuple[np.ndarray, np.ndarray]:
        """The hull's face planes: unit outward normals (F, 3) and offsets (F,), the solid
        being ``normals @ x <= offsets``."""
        _, _, n, d = _hull(self.vertices)
        return n, d


@functools.lru_cache(maxsize=256)
def _hull(vertices: tuple[Vec3, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(hull vertex indices, triangles (F, 3, 3) oriented outwards, unit normals, offsets)."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(vertices)
    try:
        hull = ConvexHull(v)
    except (QhullError, ValueError):
        raise ModelError(
            "ConvexMesh vertices: the points span no volume (all in one plane or on a line)"
        ) from None
    tris = v[hull.simplices]
    normals, offsets = hull.equations[:, :3], -hull.equations[:, 3]
    # Orient each triangle so that its right-hand normal is the outward one.
    cross = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    flip = np.einsum("ij,ij->i", cross, normals) < 0
    tris[flip] = tris[flip][:, ::-1]
    return np.unique(hull.simplices), tris, normals, offsets


@dataclass(frozen=True)
class HalfSpace:
    """The solid behind the plane through ``point`` (m) with ``normal`` (any non-zero
    length, normalized where used): the free side is where the normal points. An
    obstacle only (a floor ``HalfSpace((0, 0, 0), (0, 0, 1))``, a wall)."""

    point: Vec3
    normal: Vec3

    def __post_init__(self) -> None:
        check_fields(self, vec3, "point")
        normal = vec3(self.normal, "HalfSpace normal")
        if math.hypot(*normal) <= 1e-12:
            raise ModelError(f"HalfSpace normal: must be non-zero, got {normal}")
        object.__setattr__(self, "normal", normal)


Shape = Sphere | Capsule | Cylinder | Box | ConvexMesh | HalfSpace
SHAPE_TYPES: tuple[type, ...] = (Sphere, Capsule, Cylinder, Box, ConvexMesh, HalfSpace)


def describe(shape: object) -> str:
    """A short name for messages: the type and its position."""
    return type(shape).__name__


def load_mesh(path: str | os.PathLike[str], *, convex_hull: bool = False) -> ConvexMesh:
    """A :class:`ConvexMesh` from an STL or OBJ file (read by trimesh), in the file's units.

    Parameters
    ----------
    path : the mesh file.
    convex_hull : replace a non-convex mesh by its convex hull (by default, refused: the
        clearance of a hull is not the clearance of the part).

    Raises
    ------
    ModelError : the file is missing, empty or not a mesh, or the mesh is not convex (and
        ``convex_hull`` is false).
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: mesh file does not exist")
    if p.stat().st_size == 0:
        raise ModelError(f"{p}: mesh file is empty")
    import trimesh

    try:
        mesh: Any = trimesh.load(p, force="mesh")
    except Exception as e:  # trimesh raises many types for a file it cannot parse
        raise ModelError(f"{p}: not a readable mesh ({type(e).__name__}: {e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ModelError(f"{p}: holds no triangle mesh")
    if not mesh.is_convex:
        if not convex_hull:
            raise ModelError(
                f"{p}: the mesh is not convex; pass convex_hull=True to use its convex hull "
                f"(which fills its hollows)"
            )
    hull = mesh.convex_hull
    points = np.asarray(hull.vertices, dtype=float)
    return ConvexMesh(tuple((float(x), float(y), float(z)) for x, y, z in points))


def signed_distance(shape: Shape, points: ArrayLike) -> np.ndarray:
    """The shape's signed distance at ``points`` (..., 3): the distance to the shape
    outside it, minus the distance to its boundary inside (m). NumPy, exact."""
    p = np.asarray(points, dtype=float)
    if isinstance(shape, Sphere):
        return np.linalg.norm(p - shape.center, axis=-1) - shape.radius
    if isinstance(shape, HalfSpace):
        n = np.asarray(shape.normal) / np.linalg.norm(shape.normal)
        return (p - shape.point) @ n
    if isinstance(shape, Capsule | Cylinder):
        a, b = np.asarray(shape.a), np.asarray(shape.b)
        axis = b - a
        length = float(np.linalg.norm(axis))
        u = axis / length
        t = (p - a) @ u
        radial = np.linalg.norm(p - a - t[..., None] * u, axis=-1)
        if isinstance(shape, Capsule):
            s = np.clip(t, 0.0, length)
            return np.linalg.norm(p - a - s[..., None] * u, axis=-1) - shape.radius
        # A 2-D box in (radial, axial) coordinates.
        q = np.stack([radial - shape.radius, np.abs(t - length / 2) - length / 2], axis=-1)
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    if isinstance(shape, Box):
        local = (p - shape.center) @ shape.matrix
        q = np.abs(local) - np.asarray(shape.size) / 2
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    if isinstance(shape, ConvexMesh):
        normals, offsets = shape.planes
        inside = (p @ normals.T - offsets).max(axis=-1)
        dist = _point_triangles(p.reshape(-1, 3), shape.triangles).reshape(p.shape[:-1])
        return np.where(inside > 0, dist, inside)
    raise ModelError(f"not a shape: {shape!r}")


def _point_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (N, F) from points p (N, 1, 3) to segments a-b (F, 3)."""
    d = b - a
    t = np.clip(np.einsum("nfk,fk->nf", p - a, d) / np.einsum("fk,fk->f", d, d), 0.0, 1.0)
    return np.linalg.norm(p - a - t[..., None] * d, axis=-1)


def _point_triangles(p: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Least distance from points p (N, 3) to triangles (F, 3, 3): to the plane where the
    foot of the perpendicular falls inside the triangle, else to the nearest edge."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    x = p[:, None, :]
    height = np.einsum("nfk,fk->nf", x - a, n)
    foot = x - height[..., None] * n
    inside = np.ones(height.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("nfk,fk->nf", np.cross(v - u, foot - u), n) >= 0.0
    edges = np.minimum(
        np.minimum(_point_segments(x, a, b), _point_segments(x, b, c)), _point_segments(x, c, a)
    )
    out: np.ndarray = np.where(inside, np.abs(height), edges).min(axis=1)
    return out
