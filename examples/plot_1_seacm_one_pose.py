r"""
SEACM at one pose of the planar robot
=====================================

The available acceleration set of the paper's planar 2-link, 4-cable robot at
$\mathbf{q} = (0°, 150°)$, from rest: the zonotope $\mathcal{A}_a(\mathbf{q}, \mathbf{0})$
of eq. (7), the capability circle of radius $\varrho(\mathbf{q})$, the SEACM (eqs. 9 and
15), and dashed circles of radius $\kappa \|\dot{\mathbf{q}}\|^2$, the worst-case Coriolis
shift of the set at three joint speeds (eq. 22). This is Fig. 7b of the paper; the SEACM
there is 141.91 rad/s².
"""

import matplotlib.pyplot as plt
import numpy as np

import cablecap
from cablecap import plot, sets

robot = cablecap.robots.paper_planar()
q = np.deg2rad([0.0, 150.0])

# Several metrics in one call; cablecap.seacm(robot, q) and the like work alone.
values = cablecap.evaluate(robot, q, ("seacm", "kappa", "speed_bound"))
seacm, kappa = float(values["seacm"]), float(values["kappa"])
print(f"SEACM = {seacm:.2f} rad/s^2 (paper: 141.91), kappa = {kappa:.3f}")

# %%
# The set itself, eq. (7) at rest:
# $\mathcal{A}_a(\mathbf{q}, \mathbf{0}) = \{-M^{-1}L^T\mathbf{f} - M^{-1}\mathbf{G} :
# \underline{\mathbf{f}} \le \mathbf{f} \le \overline{\mathbf{f}}\}$, a zonotope with
# generators the columns of $-M^{-1}L^T$, offset by $-M^{-1}\mathbf{G}$.
dyn = cablecap.dynamics(robot, q)
m_inv = np.linalg.inv(dyn.M)
corners = sets.vertices(-m_inv @ dyn.L.T, dyn.f_min, dyn.f_max, -m_inv @ dyn.G)
print(f"A_a(q, 0) is a polygon with {len(corners)} vertices")

fig, ax = plt.subplots(figsize=(6.4, 5.2))
plot.acceleration_set(corners, seacm, kappa=kappa, speeds=(2.0, 4.0, 6.0), ax=ax)
fig.tight_layout()

# %%
# Eq. (12) turns the picture into a number: at joint speed $v$ the robot can still
# accelerate by at least $\varrho - \kappa v^2$ in every direction, so it keeps some
# capability at every speed below $\sqrt{\varrho / \kappa}$ (eq. 14).
print(f"speed bound (eq. 14): {float(values['speed_bound']):.2f} rad/s")
