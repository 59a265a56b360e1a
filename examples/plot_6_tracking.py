r"""
Tracking a time-optimal motion with a 5 % mass error
====================================================

The README's trajectory of the planar robot, planned on the nominal model and run on a
plant whose link masses and inertias are off by up to 5 % (:func:`cablecap.perturbed`),
with the two controllers of :func:`cablecap.track`: computed torque in joint space, and a
cable-length PD on feed-forward tensions with the pose estimated from the lengths. The
time-optimal motion uses all of the available wrench set, so the feedback soon asks for
more than the cables can give: the forces saturate and the error is set by what is left,
not by the gains.
"""

import matplotlib.pyplot as plt
import numpy as np

import cablecap

robot = cablecap.robots.paper_planar()
waypoints = np.deg2rad([[-150.0, 120.0], [0.0, 0.0], [150.0, -120.0]])
best = cablecap.time_optimal(robot, waypoints, 51)
plant = cablecap.perturbed(robot, mass=0.05, seed=1)
runs = {
    controller: cablecap.track(robot, best, controller=controller, plant=plant, dt=2e-3)
    for controller in ("computed_torque", "length_pd")
}
for controller, ds in runs.items():
    print(
        f"{controller}: largest error {ds.attrs['max_error']:.2e} rad, saturated at "
        f"{100 * float(ds.saturated.mean()):.0f} % of the steps"
    )

# %%
# The tracking error's norm over time, for both controllers.
fig, ax = plt.subplots(figsize=(6.4, 4.4))
for controller, ds in runs.items():
    ax.plot(ds.time, ds.error_norm, label=controller)
ax.set_xlabel("time (s)")
ax.set_ylabel("tracking error ||q - q_ref|| (rad)")
ax.set_title(f"{robot.name}, 5 % mass error: {best.duration:.3f} s motion")
ax.legend()
fig.tight_layout()

# %%
# The commanded cable forces of each controller, with their bounds.
fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), sharey=True)
for ax, (controller, ds) in zip(axes, runs.items(), strict=True):
    for cable in ds.cable.values:
        ax.plot(ds.time, ds.forces.sel(cable=cable), label=str(cable))
    ax.axhline(float(ds.f_max.max()), color="k", ls=":", label="f_max")
    ax.set_xlabel("time (s)")
    ax.set_title(controller)
axes[0].set_ylabel("cable force (N)")
axes[0].legend()
fig.tight_layout()
