"""Objectives over a region of poses: the worst-case SEACM, a SEACM threshold's fraction,
the static workspace's fraction, with their smooth surrogates."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .._design_space import check_objective
from .._errors import InputError
from .._jax import float64
from ._kernels import (
    REGION_CHUNK,
    compiled_clearances,
    compiled_lengths,
    compiled_poses,
    compiled_region,
)
from ._params import Design

Array = jax.Array


@dataclass(frozen=True)
class RegionObjective:
    """An objective over a region of poses, to maximise (see :func:`objective`).

    Attributes
    ----------
    design : the design.
    kind : one of :data:`OBJECTIVES`.
    poses : array, shape (N, d) — the region.
    threshold : the SEACM threshold of ``"seacm-fraction"`` (0 for ``"sw-fraction"``).
    """

    design: Design
    kind: str
    poses: np.ndarray
    threshold: float = 0.0
    _chunked: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.poses.shape[0]
        size = min(REGION_CHUNK, 1 << max(0, n - 1).bit_length())
        steps = -(-n // size)
        padded = np.concatenate([self.poses, np.repeat(self.poses[:1], steps * size - n, 0)])
        qs = np.ascontiguousarray(padded.reshape(steps, size, -1).transpose(0, 2, 1))
        weight = (np.arange(steps * size) < n).astype(float).reshape(steps, size)
        object.__setattr__(self, "_chunked", (qs, weight))

    @float64
    def surrogate(self, x: object, temperature: float) -> tuple[float, np.ndarray, float]:
        """``(surrogate value, its gradient (n,), hard value)`` at the design vector ``x``."""
        qs, weight = self._chunked
        (soft, hard), grad = compiled_region(self.design, self.kind, self.threshold)(
            jnp.asarray(x, jnp.float64), qs, weight, jnp.float64(temperature)
        )
        return float(soft), np.asarray(grad), float(hard)

    @float64
    def seacm(self, x: object) -> np.ndarray:
        """The exact SEACM at every pose of the region, shape (N,)."""
        qs, _ = self._chunked
        out = np.asarray(compiled_poses(self.design)(jnp.asarray(x, jnp.float64), qs))
        return out.reshape(-1)[: self.poses.shape[0]]

    @float64
    def shortest_cables(self, x: object) -> tuple[np.ndarray, np.ndarray]:
        """Per cable, its shortest length over the region at ``x`` (m), ``(m,)``, and the
        Jacobian of those lengths in the design, ``(m, n)``."""
        qs, weight = self._chunked
        lengths, jac = compiled_lengths(self.design)(jnp.asarray(x, jnp.float64), qs, weight)
        return np.asarray(lengths), np.asarray(jac)

    @float64
    def least_clearances(self, x: object) -> tuple[np.ndarray, np.ndarray]:
        """Per pair that can interfere (:func:`cablecap.interference.pairs`), its least
        signed clearance over the region at ``x`` (m), ``(P,)``, and the Jacobian of those
        values in the design, ``(P, n)``."""
        qs, weight = self._chunked
        got, jac = compiled_clearances(self.design)(jnp.asarray(x, jnp.float64), qs, weight)
        return np.asarray(got), np.asarray(jac)

    def hard(self, x: object) -> float:
        """The exact (hard-min, indicator) objective at ``x``."""
        return reduce_objective(self.kind, self.seacm(x), self.threshold)


def reduce_objective(kind: str, seacm_values: np.ndarray, threshold: float = 0.0) -> float:
    """The exact objective ``kind`` of SEACM values over a region ``(N,)``: their minimum,
    mean, or the fraction >= ``threshold`` (0 for ``"sw-fraction"``, eq. 18)."""
    v = np.asarray(seacm_values, dtype=float).reshape(-1)
    if kind == "worst-seacm":
        return float(np.min(v))
    if kind == "mean-seacm":
        return float(np.mean(v))
    return float(np.mean(v >= (0.0 if kind == "sw-fraction" else threshold)))


def objective(
    d: Design, region: object, kind: str = "worst-seacm", *, threshold: float = 0.0
) -> RegionObjective:
    """An objective over ``region`` (poses ``(..., d)``, or a :class:`cablecap.Grid`).

    ``kind``: ``"worst-seacm"`` (min over the poses), ``"mean-seacm"``, ``"seacm-fraction"``
    (fraction of poses with SEACM >= ``threshold``) or ``"sw-fraction"`` (threshold 0: the
    static-workspace fraction, eq. 18). Its :meth:`~RegionObjective.surrogate` at a
    temperature T is the smooth version (soft-min over facets and poses; a logistic step of
    width T for the fractions), its :meth:`~RegionObjective.hard` the exact value.
    """
    check_objective(kind)
    points = region.points() if hasattr(region, "points") else region
    poses = np.asarray(points, dtype=float)
    if poses.ndim == 0 or poses.shape[-1] != d.robot.dof:
        raise InputError(f"region: poses must have shape (..., {d.robot.dof}), got {poses.shape}")
    poses = poses.reshape(-1, d.robot.dof)
    if poses.shape[0] == 0 or not np.all(np.isfinite(poses)):
        raise InputError("region: needs at least one pose, all finite")
    if not math.isfinite(threshold):
        raise InputError(f"threshold must be finite, got {threshold}")
    if kind == "sw-fraction":
        threshold = 0.0
    return RegionObjective(d, kind, poses, float(threshold))
