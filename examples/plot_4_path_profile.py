r"""
A path: capability along it and task scaling
============================================

Along a path of poses of the planar robot: the SEACM and the MCS at each point (Fig. 11),
the estimated acceleration capability $\hat\rho(s, v) = \varrho(s) - \kappa(s)\, v^2$ over
the path parameter $s$ and the joint speed $v$ (eq. 21, Fig. 9), and the fastest
rest-to-rest speed profile that keeps the motion inside that estimate and under the MCS
(task scaling, Section 5.2.3).
"""

import matplotlib.pyplot as plt
import numpy as np

import cablecap
from cablecap import plot

robot = cablecap.robots.paper_planar()
step = np.deg2rad(3.0)
grid = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
ds = cablecap.evaluate_grid(robot, grid, ("seacm", "kappa", "mcs"))

# A polyline of poses in radians: two straight pieces inside the static workspace, the
# first crossing the q2 = +-180 deg seam (revolute joints wrap, and so does the map).
waypoints = np.deg2rad([[-60.0, -120.0], [0.0, 170.0], [60.0, 120.0]])
prof = cablecap.profile(robot, waypoints, n=121, mcs=ds.mcs)
print(f"SEACM along the path: {float(prof.seacm.min()):.1f} .. {float(prof.seacm.max()):.1f}")

# %%
# The path drawn on the MCS map (a circle at its start, a square at its end).
fig, ax = plt.subplots(figsize=(6.4, 5.6))
plot.metric_map(ds.mcs, ax=ax, paths={"path": waypoints})
fig.tight_layout()

# %%
# The SEACM and the MCS along the path, against the normalised path parameter $u$.
fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
for ax, name, units in ((axes[0], "seacm", "rad/s^2"), (axes[1], "mcs", "rad/s")):
    along = {"path": (prof.u.values, prof[name].values)}
    plot.path_profiles(along, ax=ax, ylabel=f"{name.upper()} [{units}]")
fig.tight_layout()

# %%
# Task scaling: the fastest speed profile from rest to rest, and the capability map it
# must stay inside (where $\hat\rho \ge 0$ the robot can still accelerate in every
# direction).
ts = cablecap.task_scaling(
    prof.s.values, prof.seacm.values, prof.kappa.values, prof.curvature.values, mcs=prof.mcs.values
)
print(f"fastest traversal: {ts.duration:.2f} s")
speeds = np.linspace(0.0, 8.0, 161)
rho_hat = cablecap.capability_map(prof, speeds)
fig, ax = plt.subplots(figsize=(6.4, 4.8))
plot.capability_map(
    prof.u.values,
    speeds,
    rho_hat.values,
    ax=ax,
    profile=(prof.u.values, ts.speed),
    title=f"traversal in {ts.duration:.2f} s",
)
fig.tight_layout()
