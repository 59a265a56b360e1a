"""The available acceleration set at a pose with its capability and Coriolis circles
(Fig. 7)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
from ._style import legend_proxy, new_ax


def acceleration_set(
    vertices: Any,
    seacm: float,
    *,
    kappa: float | None = None,
    speeds: Sequence[float] = (),
    ax: Axes | None = None,
    title: str | None = None,
) -> Axes:
    """The available acceleration set A_a(q, 0) of a 2-DoF robot with its capability
    circle (Fig. 7).

    Parameters
    ----------
    vertices : array, shape (k, 2) — the polygon A_a(q, 0) in rad/s^2, in order (e.g. from
        :func:`cablecap.sets.vertices`).
    seacm : the SEACM at the pose: radius of the capability circle about 0 (eq. 15), drawn
        when positive.
    kappa : the Coriolis bound kappa(q) (eq. 22); needed when ``speeds`` is given.
    speeds : joint speeds ||qdot|| (rad/s); for each a green dashed circle of radius
        kappa * v^2, the worst-case Coriolis magnitude (eq. 22).
    ax : Axes to draw on; a new figure when None.
    title : default: the SEACM.

    Returns
    -------
    The Axes, equal aspect, the origin marked with a cross.
    """
    from matplotlib.patches import Circle, Polygon

    verts = np.asarray(vertices, dtype=float)
    if verts.ndim != 2 or verts.shape[1] != 2 or len(verts) < 1:
        raise InputError(f"vertices must have shape (k, 2), got {verts.shape}")
    if not np.all(np.isfinite(verts)):
        raise InputError("vertices are not finite")
    if not math.isfinite(seacm):
        raise InputError(f"seacm must be finite, got {seacm}")
    speeds = [float(v) for v in speeds]
    bound = 0.0
    if speeds:
        if kappa is None or not math.isfinite(kappa) or kappa < 0:
            raise InputError(f"Coriolis circles need a finite kappa >= 0, got {kappa}")
        bound = float(kappa)
    ax = new_ax(ax, (6.0, 6.0))
    ax.add_patch(
        Polygon(
            verts,
            closed=True,
            facecolor="#9ecae1",
            edgecolor="#08519c",
            lw=1.5,
            alpha=0.8,
            label=r"$\mathcal{A}_a(\mathbf{q}, \mathbf{0})$",
            gid="set",
        )
    )
    if seacm > 0:
        ax.add_patch(
            Circle(
                (0.0, 0.0),
                seacm,
                fill=False,
                edgecolor="#d62728",
                lw=2,
                label=rf"capability circle $\varrho$ = {seacm:.2f} rad/s$^2$",
                gid="capability",
            )
        )
    for v in speeds:
        radius = bound * v**2  # eq. (22): ||C(q, qdot)|| <= kappa(q) ||qdot||^2
        ax.add_patch(
            Circle(
                (0.0, 0.0),
                radius,
                fill=False,
                edgecolor="#2ca02c",
                ls="--",
                lw=1.5,
                label=rf"$\kappa v^2$ = {radius:.3g}, v = {v:g} rad/s",
                gid=f"coriolis:{v:g}",
            )
        )
    ax.plot(0.0, 0.0, "k+", ms=12, mew=2, label="origin", gid="origin")
    ax.legend(
        handles=[legend_proxy(a) for a in (*ax.patches, *ax.lines)],
        loc="upper left",
        bbox_to_anchor=(0.0, -0.12),
        ncol=2,
        fontsize="small",
        frameon=False,
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
    ax.axvline(0.0, color="0.6", lw=0.5, zorder=0)
    ax.set_xlabel(r"$\ddot{q}_1$ [rad/s$^2$]")
    ax.set_ylabel(r"$\ddot{q}_2$ [rad/s$^2$]")
    if title is None:
        title = (
            f"SEACM = {seacm:.2f} rad/s$^2$"
            if seacm >= 0
            else f"SEACM = {seacm:.2f} rad/s$^2$ (outside the SW)"
        )
    ax.set_title(title)
    return ax
