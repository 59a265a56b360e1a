r"""
Workspaces of the planar robot
==============================

The static workspace (SW, eq. 18: SEACM >= 0), the wrench-closure workspace (WCW) and the
SEACM over the whole joint space of the paper's planar robot (Figs. 6 and 8). The paper
uses a 1° grid (87.1 % SW in one region, 67.4 % WCW in two); this example uses 4° so
that it runs in seconds, and the fractions come out close to the published ones.
"""

import matplotlib.pyplot as plt
import numpy as np

import cablecap
from cablecap import plot

robot = cablecap.robots.paper_planar()
step = np.deg2rad(4.0)
grid = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
ds = cablecap.evaluate_grid(robot, grid, ("seacm", "kappa", "sw", "wcw"))
print(f"{grid.size} poses")
for name in ("sw", "wcw"):
    fraction, regions = cablecap.volume_fraction(ds[name]), cablecap.components(ds[name])
    print(f"{name.upper()}: {100 * fraction:.1f} % of the poses, {regions} region(s)")

# %%
# Both joints are revolute, so the grid is periodic: the regions are counted with
# the edges wrapping round, as on a torus.
fig, axes = plt.subplots(1, 2, figsize=(12, 5.2))
plot.condition_map(ds.sw, ax=axes[0], title="static workspace")
plot.condition_map(ds.wcw, ax=axes[1], title="wrench-closure workspace")
fig.tight_layout()

# %%
# The SEACM (eq. 9) ranks the poses of the SW: how much acceleration the robot can
# produce in every direction from rest. Its maximum on the 1° grid is 187.42 rad/s² at
# (-139°, -170°) and, by the robot's mirror symmetry, at (139°, 170°).
fig, ax = plt.subplots(figsize=(6.4, 5.6))
plot.metric_map(ds.seacm, ax=ax)
fig.tight_layout()
