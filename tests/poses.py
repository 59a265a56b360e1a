"""Random poses for tests that walk many robots."""

from __future__ import annotations

import math

import numpy as np

from cablecap.model import Robot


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
