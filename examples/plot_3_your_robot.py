"""
Your own robot: a TOML file, a CASPR file
=========================================

A robot can come from cablecap's own TOML format or from a CASPR model (a pair of XML
files). This example loads the commented model file ``examples/two_link_planar.toml``
(the paper's planar robot, written by hand), writes a small CASPR pair of the same robot,
loads that too, checks that both files describe the same robot, and maps its maximum
controllable speed (MCS, Algorithm 1) over a coarse grid.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import cablecap
from cablecap import plot

# The gallery runs each script from its own folder, examples/.
robot = cablecap.load("two_link_planar.toml")
print(robot.name, "-", robot.dof, "DoF,", robot.n_cables, "cables")

# %%
# The same robot as a CASPR pair ``NAME_bodies.xml`` + ``NAME_cables.xml``: links with
# their joint, mass, centre of mass and inertia about it; cables with force bounds and
# attachments (link 0 is the base; ``attachment_reference="com"`` puts the link points
# relative to the centre of mass, as Table 1 of the paper does). CASPR's gravity is
# (0, 0, -9.81) m/s².
LINK = """  <link_rigid num="{num}" name="link {num}">
    <joint type="R_Y" q_initial="0"/>
    <physical>
      <mass>1.0</mass>
      <com_location>0.0 0.0 0.5</com_location>
      <end_location>0.0 0.0 1.0</end_location>
      <inertia ref="com">
        <Ixx>{i}</Ixx><Iyy>{i}</Iyy><Izz>0.0</Izz><Ixy>0.0</Ixy><Ixz>0.0</Ixz><Iyz>0.0</Iyz>
      </inertia>
    </physical>
    <parent><num>{parent}</num><location>0.0 0.0 {at}</location></parent>
  </link_rigid>
"""
CABLE = """    <cable_ideal name="cable {k}" attachment_reference="com">
      <properties><force_min>0.0</force_min><force_max>250.0</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>{base} 0.0 0.0</location></attachment>
        <attachment><link>{link}</link><location>{across} 0.0 0.3</location></attachment>
      </attachments>
    </cable_ideal>
"""
bodies = (
    '<?xml version="1.0" encoding="utf-8"?>\n<links>\n'
    + LINK.format(num=1, parent=0, at=0.0, i=1 / 12)
    + LINK.format(num=2, parent=1, at=1.0, i=1 / 12)
    + "</links>\n"
)
table1 = ((-0.5, 1, -0.1), (-1.5, 2, -0.1), (0.5, 1, 0.1), (1.5, 2, 0.1))
cables = (
    '<?xml version="1.0" encoding="utf-8"?>\n<cables default_cable_set="paper">\n'
    '  <cable_set id="paper">\n'
    + "".join(
        CABLE.format(k=k, base=base, link=link, across=across)
        for k, (base, link, across) in enumerate(table1, start=1)
    )
    + "  </cable_set>\n</cables>\n"
)
with tempfile.TemporaryDirectory() as folder:
    (Path(folder) / "planar_bodies.xml").write_text(bodies, encoding="utf-8")
    (Path(folder) / "planar_cables.xml").write_text(cables, encoding="utf-8")
    from_caspr = cablecap.load(Path(folder) / "planar_bodies.xml")

# A CASPR robot is named after its files, and CASPR marks every attachment of a cable
# "com" or "joint", the base's too (where both mean the world frame). Everything the
# dynamics use is the same, float for float (both files write 1/12 as the float nearest
# to it):
print("CASPR robot:", from_caspr.name)
same = (
    from_caspr.links == robot.links
    and from_caspr.attachment_points() == robot.attachment_points()
    and [(c.f_min, c.f_max) for c in from_caspr.cables]
    == [(c.f_min, c.f_max) for c in robot.cables]
    and from_caspr.gravity == robot.gravity
)
print("same links, attachment points, force bounds and gravity:", same)

# %%
# ``cablecap.save`` writes any robot as TOML (``load(save(robot)) == robot``), so a
# CASPR model converts to the commented format once and is edited from there.
#
# The MCS of Algorithm 1 over a 5° grid, with the box neighbourhood that reproduces the
# paper's 7.69 rad/s on the 1° grid (a coarser grid gives a coarser estimate).
step = np.deg2rad(5.0)
grid = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
ds = cablecap.evaluate_grid(robot, grid, ("seacm", "kappa", "mcs"))
at_q2 = ds.seacm.sel(q1=0.0, q2=np.deg2rad(150.0), method="nearest")
print(f"SEACM at (0, 150) deg: {float(at_q2):.2f} rad/s^2 (paper: 141.91)")
print(f"MCS maximum on the 5 deg grid: {float(ds.mcs.max()):.2f} rad/s")

fig, ax = plt.subplots(figsize=(6.4, 5.6))
plot.metric_map(ds.mcs, ax=ax)
fig.tight_layout()
