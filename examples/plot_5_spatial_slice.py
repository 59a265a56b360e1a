"""
SEACM slice of the spatial robot
================================

The paper's 6-DoF, 7-cable spatial robot (Section 5.3) at zero rotation: the SEACM over
the x-y plane at height z = 0.5 m, on a 0.05 m grid (the paper uses 0.01 m and several
heights, Figs. 13-15). Poses outside the static workspace, and the few where a cable has
zero length (no direction, so no metric), are drawn grey.
"""

import matplotlib.pyplot as plt

import cablecap
from cablecap import plot

robot = cablecap.robots.paper_spatial()
print(robot.name, "coordinates:", robot.coordinates)

grid = cablecap.make_grid(
    robot,
    {"x": (0.0, 1.0 + 1e-9, 0.05), "y": (0.0, 1.0 + 1e-9, 0.05)},
    fixed={"z": 0.5, "a": 0.0, "b": 0.0, "c": 0.0},
)
ds = cablecap.evaluate_grid(robot, grid, ("seacm", "sw", "wcw"))
print(f"{grid.size} poses at z = 0.5 m")
print(f"SW : {100 * cablecap.volume_fraction(ds.sw):.1f} % of the slice")
print(f"WCW: {100 * cablecap.volume_fraction(ds.wcw):.1f} % of the slice")

# %%
# As the paper observes, the SW is larger than the WCW, and the SEACM is larger towards
# the middle of the frame.
fig, axes = plt.subplots(1, 2, figsize=(12, 5.4))
plot.metric_map(ds.seacm, ax=axes[0], title="SEACM at z = 0.5 m")
plot.condition_map(ds.wcw, ax=axes[1], title="WCW at z = 0.5 m")
fig.tight_layout()
