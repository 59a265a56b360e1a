"""
SEACM at one pose of the planar robot
=====================================

The available acceleration set of the paper's planar 2-link, 4-cable robot at
q = (0°, 150°), from rest: the zonotope A_a(q, 0) of eq. (7), the capability circle of
radius SEACM (eqs. 9 and 15), and dashed circles of radius kappa ||qdot||^2, the
worst-case Coriolis shift of the set at three joint speeds (eq. 22). This is Fig. 7b of
the paper; the SEACM there is 141.91 rad/s^2.
"""

import matplotlib.pyplot as plt
import numpy as np

import cablecap
from cablecap import plot, sets

robot = cablecap.robots.paper_planar()
q = np.deg2rad([0.0, 150.0])

# Several metrics at once (one compiled program); cablecap.seacm(robot, q) alone works too.
values = cablecap.evaluate(robot, q, ("seacm", "kappa", "speed_bound"))
seacm, kappa = float(values["seacm"]), float(values["kappa"])
print(f"SEACM = {seacm:.2f} rad/s^2 (paper: 141.91), kappa = {kappa:.3f}")

# %%
# The set itself: A_a(q, 0) = {-M^-1 L^T f - M^-1 G : f_min <= f <= f_max} (eq. 7 with
# qdot = 0), a zonotope with generators -M^-1 L^T and centre offset -M^-1 G.
dyn = cablecap.dynamics(robot, q)
m_inv = np.linalg.inv(dyn.M)
corners = sets.vertices(-m_inv @ dyn.L.T, dyn.f_min, dyn.f_max, -m_inv @ dyn.G)
print(f"A_a(q, 0) is a polygon with {len(corners)} vertices")

fig, ax = plt.subplots(figsize=(6.4, 5.2))
plot.acceleration_set(corners, seacm, kappa=kappa, speeds=(2.0, 4.0, 6.0), ax=ax)
fig.tight_layout()

# %%
# Eq. (12) turns the picture into a number: at joint speed v the robot can still
# accelerate by at least SEACM - kappa v^2 in every direction, so it keeps that
# capability for every speed below sqrt(SEACM / kappa) (eq. 14).
print(f"speed bound (eq. 14): {float(values['speed_bound']):.2f} rad/s")
