"""Random poses for tests that walk many robots."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from cablecap import _soa
from cablecap.model import Robot
from cablecap.multibody import frames, point


def joint_limit_poses(robot: Robot, n: int = 20, seed: int = 0) -> np.ndarray:
    """n random poses within the joint limits, or within +-pi (angles) / +-1 m."""
    rng = np.random.default_rng(seed)
    lo, hi = [], []
    for lk in robot.links:
        for k, unit in enumerate(lk.joint_type.units):
            box = math.pi if unit == "rad" else 1.0
            a = lk.q_min[k] if lk.q_min is not None and math.isfinite(lk.q_min[k]) else -box
            b = lk.q_max[k] if lk.q_max is not None and math.isfinite(lk.q_max[k]) else box
            lo.append(a)
            hi.append(b)
    return rng.uniform(lo, hi, size=(n, robot.dof))


def cable_lengths(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Cable lengths ``(n, m)`` at poses ``q (n, d)`` by forward kinematics alone (straight
    segments between attachment points): no derivatives, a small program, for tests that
    only need to know where every cable has a length."""

    def lengths(x: jax.Array) -> jax.Array:
        rots, origins = frames(robot, list(x))
        out = []
        for path in robot.attachment_points():
            pts = [point(rots[k], origins[k], loc) for k, loc in path]
            out.append(
                sum(
                    jnp.sqrt(_soa.as_array(_soa.dot(d, d), x[0]))
                    for d in (
                        [_soa.sub(b_, a_) for a_, b_ in zip(a, b, strict=True)]
                        for a, b in zip(pts, pts[1:], strict=False)
                    )
                )
            )
        return jnp.stack(out)

    with jax.enable_x64(True):
        return np.asarray(jax.jit(lengths)(jnp.asarray(q.T))).T
