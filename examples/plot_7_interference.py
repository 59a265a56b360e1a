"""
Cables in space: the interference-free workspace
================================================

The paper's spatial robot with a box platform (0.3 x 0.2 x 0.1 m: its corners are the
cable attachments) and 2 mm cables, in a room with a floor and a pillar (a box obstacle,
0.12 m square, from the floor to 0.8 m high). `cablecap.clearance` gives the least
signed distance between cables, platform and obstacles (negative where they interfere);
`ifw` is where it is not negative. On the z = 0.5 m slice at zero rotation, the
wrench-closure workspace (WCW) is cut by the pillar: where a cable would run through it,
or the platform hit it.
"""

import dataclasses

import matplotlib.pyplot as plt

import cablecap
from cablecap import plot
from cablecap.shapes import Box, HalfSpace

base = cablecap.robots.paper_spatial()
platform = dataclasses.replace(base.links[0], shapes=(Box((0, 0, 0), (0.3, 0.2, 0.1)),))
robot = dataclasses.replace(
    base,
    links=(platform,),
    cables=tuple(dataclasses.replace(c, diameter=0.002) for c in base.cables),
    obstacles=(
        # The floor: the lower anchors lie on it, so their cables leave from it (attached).
        HalfSpace((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
        Box((0.72, 0.3, 0.4), (0.12, 0.12, 0.8)),  # a pillar
    ),
)

grid = cablecap.make_grid(
    robot,
    {"x": (0.1, 0.9 + 1e-9, 0.04), "y": (0.1, 0.9 + 1e-9, 0.04)},
    fixed={"z": 0.5, "a": 0.0, "b": 0.0, "c": 0.0},
)
ds = cablecap.evaluate_grid(robot, grid, ("wcw", "ifw", "clearance"))
both = ds.wcw & ds.ifw
both.attrs.update(long_name="WCW and interference-free")
print(f"{grid.size} poses at z = 0.5 m")
print(f"WCW                     : {100 * cablecap.volume_fraction(ds.wcw):.1f} % of the slice")
print(f"interference-free       : {100 * cablecap.volume_fraction(ds.ifw):.1f} %")
print(f"WCW and interference-free: {100 * cablecap.volume_fraction(both):.1f} %")

# %%
# The clearance map (m) and the WCW that remains once interference is taken out.
fig, axes = plt.subplots(1, 2, figsize=(12, 5.4), layout="constrained")
plot.metric_map(ds.clearance, ax=axes[0], title="least clearance, z = 0.5 m")
plot.condition_map(both, ax=axes[1])

# %%
# The robot at a pose where a cable passes the pillar: the pair closest to interfering
# is drawn in red, its clearance in the title.
ax = plot.robot(robot, [0.55, 0.45, 0.5, 0.0, 0.0, 0.0])
