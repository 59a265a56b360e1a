"""Independent reference implementations the tests compare cablecap against.

Each function is self-contained (numpy and scipy only) and deliberately naive.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import ConvexHull


def hull_facets(
    generators: np.ndarray, lower: np.ndarray, upper: np.ndarray, center: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Facets of one full-dimensional zonotope from the convex hull of its 2^m corners.

    Parameters
    ----------
    generators : ndarray, shape (d, m), d >= 2
    lower, upper : ndarray, shape (m,)
    center : ndarray, shape (d,)

    Returns
    -------
    normals : ndarray, shape (F, d)
        Qhull's outward unit normals (triangulated, so a facet may repeat).
    offsets : ndarray, shape (F,)
        ``max_{z in Z} n.z`` for each normal.
    """
    generators = np.asarray(generators, dtype=float)
    choices = np.array(list(itertools.product(*zip(lower, upper, strict=True))), dtype=float)
    corners = center + choices @ generators.T
    equations = ConvexHull(corners).equations
    return equations[:, :-1], -equations[:, -1]


def hull_signed_distance(
    generators: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    center: np.ndarray,
    points: np.ndarray,
) -> np.ndarray:
    """``min`` over hull facets of ``offset - n.p`` for one zonotope, shape (P,).

    ``points`` has shape (P, d). This is the 2^m-corners + ConvexHull baseline.
    """
    normals, offsets = hull_facets(generators, lower, upper, center)
    return np.min(offsets[None, :] - np.asarray(points) @ normals.T, axis=1)
