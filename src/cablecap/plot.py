"""Figures of the paper's Section 5 from cablecap results.

Every helper draws on a given Matplotlib ``ax`` (or ``axes`` for the multi-panel one),
creating a figure when none is given, and returns what it drew on; nothing here shows,
prints or changes global settings, so callers and tests choose the backend.

- :func:`condition_map`: a boolean workspace condition over two coordinates (Fig. 6).
- :func:`metric_map`: a float metric over two coordinates with optional paths (Figs. 8, 10).
- :func:`acceleration_set`: A_a(q, 0), the capability circle and Coriolis circles (Fig. 7).
- :func:`capability_map`: the ACM estimate over path parameter and speed (Fig. 9).
- :func:`path_profiles`: a quantity along several paths (Fig. 11).
- :func:`overlay_profile`: one more speed profile on a drawn map, added to its legend.
- :func:`phase_plane`: path speed over the path, the exact limit curve and profiles.
- :func:`tension_profiles`: cable forces over time with their bounds.
- :func:`slices`: x-y slices of a 3-D result at several heights (Figs. 13-15).
- :func:`save`: PNG and PDF side by side.

Coordinates whose ``units`` attribute is ``"rad"`` are shown in degrees.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

from ._errors import InputError
from .registry import readable
from .workspace import components, volume_fraction

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure

__all__ = [
    "acceleration_set",
    "capability_map",
    "condition_map",
    "metric_map",
    "overlay_profile",
    "path_profiles",
    "phase_plane",
    "save",
    "slices",
    "tension_profiles",
]

#: Colours of a boolean condition: outside, inside.
CONDITION_COLORS = ("#dcdcdc", "#3b6ea8")
#: Colour of poses with no (or non-positive) metric value.
BLANK_COLOR = "#e8e8e8"
#: Line colours of overlaid paths (drawn with a black outline, so they read on any map).
PATH_COLORS = ("#e41a1c", "#00bfff", "#ff7f00", "#f781bf", "#ffffff", "#a65628")

#: Legend text of the hatched region of :func:`capability_map` (Fig. 9).
NEGATIVE_LABEL = r"$\hat\rho < 0$: not certified by eq. (21)"
#: Legend texts of the paths' markers (Figs. 8, 10).
STARTS = "start: circle, in its path's colour"
ENDS = "end: square, in its path's colour"

_FIGSIZE = (6.4, 5.0)


# --------------------------------------------------------------------------- helpers


def _new_ax(ax: Axes | None, figsize: tuple[float, float] = _FIGSIZE) -> Axes:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, new = plt.subplots(figsize=figsize, layout="constrained")
    return new


def units_text(units: str) -> str:
    """Units as mathtext exponents: ``rad/s^2`` -> ``rad/s$^{2}$``."""
    out: list[str] = []
    for part in units.split("^"):
        if out:
            digits = ""
            while part and (part[0].isdigit() or (part[0] == "-" and not digits)):
                digits, part = digits + part[0], part[1:]
            out.append(f"$^{{{digits}}}$" if digits else "^")
        out.append(part)
    return "".join(out)


def _label(attrs: Mapping[str, Any], fallback: str, width: int = 45) -> str:
    """``long_name [units]`` wrapped to ``width`` characters (colour bars are short); a
    mixed unit (``"m/s^2 | rad/s^2"``) reads ``[m/s^2 and rad/s^2, mixed]``
    (:func:`cablecap.registry.readable`)."""
    name = str(attrs.get("long_name", fallback) or fallback)
    units = readable(str(attrs.get("units", "")))
    # Wrap the name only: a mathtext exponent split across lines would not render.
    if len(name) > width:
        name = "\n".join(textwrap.wrap(name, width))
    return f"{name} [{units_text(units)}]" if units not in ("", "1") else name


class _Coord:
    """One map coordinate in display units: degrees for radians, else as stored."""

    def __init__(self, da: xr.DataArray, dim: str) -> None:
        if dim not in da.coords:
            raise InputError(f"dimension {dim!r} has no coordinate values")
        coord = da[dim]
        self.dim = dim
        units = str(coord.attrs.get("units", ""))
        self.scale = 180.0 / math.pi if units == "rad" else 1.0
        self.units = "deg" if units == "rad" else units
        self.values = np.asarray(coord.values, dtype=float) * self.scale
        if self.values.ndim != 1 or self.values.size == 0:
            raise InputError(f"coordinate {dim!r} must be a non-empty 1-D array")
        if self.values.size > 1 and not np.all(np.diff(self.values) > 0):
            raise InputError(f"coordinate {dim!r} must be increasing")
        step = float(coord.attrs.get("step", 0.0)) * self.scale
        if step <= 0:
            step = float(np.diff(self.values).min()) if self.values.size > 1 else 1.0
        self.step = step
        # A periodic axis covers exactly one period [first, first + n * step).
        self.period: float | None = (
            self.values.size * step if bool(coord.attrs.get("periodic", 0)) else None
        )

    @property
    def label(self) -> str:
        return f"{self.dim} [{self.units}]" if self.units else self.dim

    @property
    def limits(self) -> tuple[float, float]:
        if self.period is not None:
            return float(self.values[0]), float(self.values[0] + self.period)
        half = self.step / 2
        return float(self.values[0] - half), float(self.values[-1] + half)

    def cells(self) -> np.ndarray:
        """Cell centres, with the first repeated one period on if periodic so that the
        colour map fills the axis up to ``first + period``."""
        if self.period is None:
            return self.values
        return np.append(self.values, self.values[0] + self.period)

    def locate(self, ax: Axes, axis: str) -> None:
        """Round-number ticks in degrees (30, 60, 90 ... rather than 50, 100, 150)."""
        if self.units != "deg":
            return
        from matplotlib.ticker import MultipleLocator

        lo, hi = self.limits
        span = hi - lo
        base = next((b for b in (1, 2, 5, 10, 15, 30, 45, 60, 90) if span / b <= 8), 180)
        (ax.xaxis if axis == "x" else ax.yaxis).set_major_locator(MultipleLocator(base))


def _map_coords(da: xr.DataArray) -> tuple[_Coord, _Coord]:
    if da.ndim != 2:
        raise InputError(
            f"a map needs a 2-D DataArray, got dims {da.dims}; select a slice first "
            "(e.g. da.sel(z=0.3, method='nearest'))"
        )
    return _Coord(da, str(da.dims[0])), _Coord(da, str(da.dims[1]))


def _cell_values(da: xr.DataArray, cx: _Coord, cy: _Coord) -> np.ndarray:
    """Values as (len(y cells), len(x cells)) for pcolormesh, wrapping periodic axes."""
    values = np.asarray(da.transpose(cx.dim, cy.dim).values).T
    if cx.period is not None:
        values = np.concatenate([values, values[:, :1]], axis=1)
    if cy.period is not None:
        values = np.concatenate([values, values[:1, :]], axis=0)
    return values


def _finish_map(ax: Axes, cx: _Coord, cy: _Coord) -> None:
    ax.set_xlim(*cx.limits)
    ax.set_ylim(*cy.limits)
    ax.set_xlabel(cx.label)
    ax.set_ylabel(cy.label)
    cx.locate(ax, "x")
    cy.locate(ax, "y")
    if cx.units == cy.units:
        ax.set_aspect("equal")


def _short_name(da: xr.DataArray) -> str:
    if da.name is not None:
        return str(da.name).upper()
    return str(da.attrs.get("long_name", "condition")).split(":")[0]


def _condition_mesh(ax: Axes, da: xr.DataArray, cx: _Coord, cy: _Coord) -> ScalarMappable:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    inside = np.asarray(_cell_values(da, cx, cy), dtype=bool).astype(float)
    cmap = ListedColormap(list(CONDITION_COLORS))
    norm = BoundaryNorm([-0.5, 0.5, 1.5], cmap.N)
    return ax.pcolormesh(
        cx.cells(),
        cy.cells(),
        inside,
        cmap=cmap,
        norm=norm,
        shading="nearest",
        rasterized=True,
    )


def _condition_colorbar(
    fig: Figure, mappable: ScalarMappable, ax: Axes | Sequence[Axes], name: str
) -> None:
    cbar = fig.colorbar(mappable, ax=ax, ticks=[0, 1], shrink=0.5, aspect=10)
    cbar.ax.set_yticklabels(["outside", f"in {name}"])


def _positive(values: np.ndarray) -> np.ma.MaskedArray:
    """Mask NaN and non-positive values: zero capability is not a colour on the scale."""
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.ma.masked_where(~(values > 0), values)


def _blank_cmap(cmap: str | Colormap) -> Colormap:
    import matplotlib as mpl

    base = mpl.colormaps[cmap] if isinstance(cmap, str) else cmap
    return base.with_extremes(bad=BLANK_COLOR)  # a copy: the registered map is untouched


def _figure(ax: Axes) -> Figure:
    fig = ax.get_figure()
    if fig is None:  # pragma: no cover - an Axes always belongs to a figure
        raise InputError("the Axes is not attached to a figure")
    return fig  # type: ignore[return-value]


# --------------------------------------------------------------------------- Fig. 6


def _legend_below(ax: Axes, handles: list[Any], ncol: int = 3) -> None:
    """A compact legend under the axes, out of the way of the map or contours."""
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.0, -0.12),
        ncol=ncol,
        fontsize="small",
        frameon=False,
    )


def condition_map(da: xr.DataArray, ax: Axes | None = None, title: str | None = None) -> Axes:
    """A boolean workspace condition (SW, PCW or WCW) over two coordinates (Fig. 6).

    Parameters
    ----------
    da : DataArray of bool, 2-D, dims (x-axis dim, y-axis dim) — e.g. ``ds["sw"]``.
    ax : Axes to draw on; a new figure when None.
    title : text before the volume fraction; default the condition's name.

    Returns
    -------
    The Axes. Inside poses in one colour, outside in another; a two-entry colour bar says
    which. The title gives the volume fraction and the number of connected regions
    (periodic coordinates wrapping).
    """
    cx, cy = _map_coords(da)
    ax = _new_ax(ax)
    mesh = _condition_mesh(ax, da, cx, cy)
    name = _short_name(da)
    _condition_colorbar(_figure(ax), mesh, ax, name)
    _finish_map(ax, cx, cy)
    fraction = volume_fraction(da)
    n = components(da)
    head = name if title is None else title
    regions = f"{n} connected region" + ("" if n == 1 else "s")
    summary = f"{100 * fraction:.1f} % of poses, {regions}"
    ax.set_title(f"{head}: {summary}" if head else summary)
    return ax


# --------------------------------------------------------------------------- Figs. 8, 10


def _split_periodic(points: np.ndarray, coords: Sequence[_Coord]) -> np.ndarray:
    """A path in display units as one polyline with NaN rows where it crosses a seam.

    Consecutive poses are joined the short way round each periodic axis (a jump of more
    than half a period is a crossing, as ``np.unwrap`` reads it); at a crossing the line
    runs to the seam, breaks, and resumes from the opposite edge, so no segment spans the
    plot. Returns shape (k, 2), k >= n.
    """
    lows = np.array([c.limits[0] for c in coords])
    periods = np.array([c.period if c.period is not None else np.inf for c in coords])
    unwrapped = points.copy()
    for d, c in enumerate(coords):
        if c.period is not None:
            unwrapped[:, d] = np.unwrap(points[:, d], period=c.period)
    finite = np.isfinite(periods)
    # Which copy of the plot each pose lies in; non-periodic axes always copy 0.
    turns = np.zeros_like(unwrapped, dtype=np.int64)
    turns[:, finite] = np.floor((unwrapped[:, finite] - lows[finite]) / periods[finite])
    shift = np.where(finite, periods, 0.0)
    out = [unwrapped[0] - turns[0] * shift]
    for i in range(1, len(unwrapped)):
        a, b = unwrapped[i - 1], unwrapped[i]
        current = turns[i - 1].copy()
        crossings = []
        for axis in np.flatnonzero(turns[i] != turns[i - 1]):
            # unwrap keeps steps below half a period, so a step crosses at most one seam.
            seam = lows[axis] + max(turns[i, axis], turns[i - 1, axis]) * periods[axis]
            crossings.append(((seam - a[axis]) / (b[axis] - a[axis]), int(axis)))
        for t, d in sorted(crossings):
            at = a + t * (b - a)
            out.append(at - current * shift)
            out.append(np.full(2, np.nan))
            current[d] = turns[i, d]
            out.append(at - current * shift)
        out.append(b - turns[i] * shift)
    return np.array(out)


def _draw_paths(ax: Axes, paths: Mapping[str, Any], cx: _Coord, cy: _Coord) -> None:
    from matplotlib import patheffects

    scale = np.array([cx.scale, cy.scale])
    for k, (name, pts) in enumerate(paths.items()):
        arr = np.asarray(pts, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 1:
            raise InputError(f"path {name!r}: poses must have shape (n, 2), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"path {name!r}: poses are not finite")
        line = _split_periodic(arr * scale, (cx, cy))
        color = PATH_COLORS[k % len(PATH_COLORS)]
        ax.plot(
            line[:, 0],
            line[:, 1],
            color=color,
            lw=2,
            label=str(name),
            gid=f"path:{name}",
            path_effects=[patheffects.withStroke(linewidth=3.5, foreground="k")],
        )
        # Paths often share their ends: each later path's markers are smaller and drawn on
        # top, so every path's own colour shows (nested) where they coincide.
        size = max(13.0 - 4.0 * k, 5.0)
        start, end = line[0], line[-1]
        for at, marker, what in ((start, "o", "start"), (end, "s", "end")):
            ax.plot(
                *at,
                marker,
                color=color,
                mec="k",
                ms=size,
                zorder=3 + k,
                gid=f"path-{what}:{name}",
            )


def metric_map(
    da: xr.DataArray,
    *,
    ax: Axes | None = None,
    paths: Mapping[str, Any] | None = None,
    title: str | None = None,
    cmap: str | Colormap = "viridis",
) -> Axes:
    """A float metric (SEACM, MCS, ...) over two coordinates, with optional paths
    (Figs. 8 and 10).

    Parameters
    ----------
    da : DataArray of float, 2-D, dims (x-axis dim, y-axis dim). NaN and non-positive
        values are drawn in a neutral grey, off the colour scale.
    ax : Axes to draw on; a new figure when None.
    paths : mapping name -> array, shape (n, 2): poses in the DataArray's coordinate units
        (radians for revolute joints), columns in the order of ``da.dims``. Each is one
        line (labelled) with a circle at its start and a square at its end; on periodic
        axes the line breaks at the seam instead of crossing the plot.
    title : default: the maximum value and where it is.
    cmap : colour map for positive values.

    Returns
    -------
    The Axes, with a colour bar labelled ``long_name [units]``.
    """
    cx, cy = _map_coords(da)
    ax = _new_ax(ax)
    values = _positive(_cell_values(da, cx, cy))
    top = float(values.max()) if values.count() else 1.0
    mesh = ax.pcolormesh(
        cx.cells(),
        cy.cells(),
        values,
        cmap=_blank_cmap(cmap),
        vmin=0.0,
        vmax=top,
        shading="nearest",
        rasterized=True,
    )
    name = _short_name(da) if da.name is not None else "value"
    _figure(ax).colorbar(mesh, ax=ax, label=_label(da.attrs, name))
    from matplotlib.patches import Patch

    handles: list[Any] = [Patch(color=BLANK_COLOR, label=f"{name} \u2264 0 or undefined")]
    if paths:
        _draw_paths(ax, paths, cx, cy)
        from matplotlib.lines import Line2D

        # Each path's entry: its line with its own start marker (circle); squares end.
        handles = [
            Line2D(
                [],
                [],
                color=h.get_color(),
                lw=2,
                marker="o",
                mec="k",
                label=str(h.get_label()),
            )
            for h in ax.get_lines()
            if str(h.get_gid()).startswith("path:")
        ] + [
            Line2D([], [], ls="none", marker="o", color="w", mec="k", label=STARTS),
            Line2D([], [], ls="none", marker="s", color="w", mec="k", label=ENDS),
            *handles,
        ]
    _legend_below(ax, handles)
    _finish_map(ax, cx, cy)
    if title is None:
        title = _default_title(da, cx, cy, name)
    ax.set_title(title)
    return ax


def _number(x: float) -> str:
    """A grid value for a title: 1e-14 from summing steps is 0."""
    return f"{float(np.round(x, 9)) + 0.0:.4g}"


def _default_title(da: xr.DataArray, cx: _Coord, cy: _Coord, name: str) -> str:
    values = np.asarray(da.transpose(cx.dim, cy.dim).values, dtype=float)
    if not np.any(np.isfinite(values)):
        return f"{name}: no values"
    i, j = np.unravel_index(np.nanargmax(values), values.shape)
    units = units_text(readable(str(da.attrs.get("units", ""))))
    where = f"({_number(cx.values[i])}, {_number(cy.values[j])}) {cx.units}"
    return f"{name}: max {values[i, j]:.4g} {units} at {where}"


# --------------------------------------------------------------------------- Fig. 7


def _legend_proxy(artist: Any) -> Any:
    """Circles as line samples in the legend: an unfilled patch shows as an empty box."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    if isinstance(artist, Circle):
        return Line2D(
            [],
            [],
            color=artist.get_edgecolor(),
            ls=artist.get_linestyle(),
            lw=artist.get_linewidth(),
            label=artist.get_label(),
        )
    return artist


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
    ax = _new_ax(ax, (6.0, 6.0))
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
        handles=[_legend_proxy(a) for a in (*ax.patches, *ax.lines)],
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


# --------------------------------------------------------------------------- Fig. 9


def capability_map(
    s: Any,
    speeds: Any,
    rho_hat: Any,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    profile: tuple[Any, Any] | None = None,
    profile_label: str = "speed profile",
) -> Axes:
    """Filled contours of the ACM estimate rho_hat(s, v) = SEACM(s) - kappa(s) v^2
    (eq. 21) along a path (Fig. 9).

    Parameters
    ----------
    s : array, shape (n,) — path parameter, increasing.
    speeds : array, shape (k,) — joint speeds ||qdot|| (rad/s), increasing.
    rho_hat : array, shape (n, k) — the estimate at every (s, v), rad/s^2.
    ax : Axes to draw on; a new figure when None.
    title : optional title.
    profile : optional (s, v) arrays of equal length: a speed profile drawn on top.
    profile_label : its legend text.

    Returns
    -------
    The Axes. Positive values are coloured (colour bar, round evenly spaced ticks); the
    negative region is grey and hatched; the zero contour (the usable-speed boundary) is
    bold black. rho_hat is a lower bound on the ACM (eq. 12), so the hatched region is
    where the estimate certifies no acceleration margin, not where a motion is impossible:
    an exact profile (one wrench checked against the available wrench set, e.g.
    :func:`cablecap.time_optimal`'s, drawn with :func:`overlay_profile`) may run there.
    """
    s_arr = np.asarray(s, dtype=float)
    v_arr = np.asarray(speeds, dtype=float)
    rho = np.asarray(rho_hat, dtype=float)
    if s_arr.ndim != 1 or v_arr.ndim != 1 or s_arr.size < 2 or v_arr.size < 2:
        raise InputError("s and speeds must be 1-D with at least two values each")
    if rho.shape != (s_arr.size, v_arr.size):
        raise InputError(
            f"rho_hat must have shape (len(s), len(speeds)) = {(s_arr.size, v_arr.size)}, "
            f"got {rho.shape}"
        )
    if not np.all(np.isfinite(rho)):
        raise InputError("rho_hat must be finite")
    ax = _new_ax(ax)
    z = rho.T  # contourf wants (len(y), len(x))
    low, high = float(z.min()), float(z.max())
    if high > 0:
        from matplotlib.ticker import MaxNLocator

        # Round-number levels from 0 (the usable-speed boundary) up to the maximum.
        ticks = np.asarray(MaxNLocator(10).tick_values(0.0, high), dtype=float)
        ticks = ticks[(ticks >= 0) & (ticks <= high)]
        levels = np.append(ticks[ticks < high], high)
        filled = ax.contourf(s_arr, v_arr, z, levels=levels, cmap="viridis", extend="neither")
        # Ticks on the round levels only: the top level is the maximum itself.
        _figure(ax).colorbar(
            filled,
            ax=ax,
            ticks=ticks,
            label=r"$\hat\rho(s, v)$ = SEACM $-\ \kappa v^2$ [rad/s$^2$]",
        )
    if low < 0:
        neg = ax.contourf(s_arr, v_arr, z, levels=[low, 0.0], colors=["0.8"], hatches=["//"])
        neg.set_gid("negative")
    if low < 0 < high:
        zero = ax.contour(s_arr, v_arr, z, levels=[0.0], colors="k", linewidths=2.5)
        zero.set_gid("zero")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [
        Line2D([], [], color="k", lw=2.5, label=r"$\hat\rho = 0$: usable-speed boundary"),
        Patch(facecolor="0.8", hatch="//", label=NEGATIVE_LABEL),
    ]
    if profile is not None:
        ps, pv = (np.asarray(p, dtype=float) for p in profile)
        if ps.shape != pv.shape or ps.ndim != 1:
            raise InputError(
                f"profile s and v must be 1-D of equal length, got {ps.shape} and {pv.shape}"
            )
        (line,) = ax.plot(ps, pv, color="#d62728", lw=2, label=profile_label, gid="profile")
        handles.append(line)
    _legend_below(ax, handles, ncol=2)
    ax.set_xlim(s_arr[0], s_arr[-1])
    ax.set_ylim(v_arr[0], v_arr[-1])
    ax.set_xlabel("path parameter s [-]")
    ax.set_ylabel(r"joint speed $\|\dot{\mathbf{q}}\|$ [rad/s]")
    if title is not None:
        ax.set_title(title)
    return ax


# --------------------------------------------------------------------------- Fig. 11


def path_profiles(
    profiles: Mapping[str, tuple[Any, Any]],
    *,
    ax: Axes | None = None,
    ylabel: str = "",
    title: str | None = None,
) -> Axes:
    """A quantity along several paths (Fig. 11).

    Parameters
    ----------
    profiles : mapping name -> (s, values), arrays of shape (n,) each; s is the normalised
        path parameter in [0, 1].
    ax : Axes to draw on; a new figure when None.
    ylabel : y-axis label, with units (e.g. ``"MCS [rad/s]"``).
    title : optional title.

    Returns
    -------
    The Axes, one labelled line per path.
    """
    ax = _new_ax(ax, (6.4, 4.0))
    for k, (name, (s, values)) in enumerate(profiles.items()):
        s_arr, y = np.asarray(s, dtype=float), np.asarray(values, dtype=float)
        if s_arr.ndim != 1 or s_arr.shape != y.shape:
            raise InputError(
                f"profile {name!r}: s and values must be 1-D of equal length, got "
                f"{s_arr.shape} and {y.shape}"
            )
        ax.plot(
            s_arr,
            y,
            color=PATH_COLORS[k % len(PATH_COLORS)],
            lw=2,
            label=str(name),
            gid=f"profile:{name}",
        )
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("normalised path parameter s [-]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if profiles:
        ax.legend()
    if title is not None:
        ax.set_title(title)
    return ax


def overlay_profile(
    ax: Axes,
    s: Any,
    v: Any,
    label: str,
    *,
    color: str = "#ff7f0e",
    linestyle: str = "-",
    gid: str = "overlay",
) -> Axes:
    """Draw one more speed profile on an Axes that :func:`capability_map` drew, and add it
    to the legend below it (e.g. the exact time-optimal profile beside the conservative one).

    Parameters
    ----------
    ax : the Axes, with or without a legend.
    s, v : array, shape (n,) — path parameter and speed, in the Axes' coordinates.
    label : legend text.

    Returns
    -------
    The Axes.
    """
    ps, pv = _profile_arrays(s, v, label)
    (line,) = ax.plot(ps, pv, color=color, lw=2, ls=linestyle, label=label, gid=gid)
    legend = ax.get_legend()
    handles: list[Any] = []
    if legend is not None:
        # The legend's own handles are copies without labels: give them their texts back.
        for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
            if handle is not None:
                handle.set_label(text.get_text())
                handles.append(handle)
    _legend_below(ax, [*handles, line], ncol=2)
    return ax


def _profile_arrays(s: Any, v: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    ps, pv = np.asarray(s, dtype=float), np.asarray(v, dtype=float)
    if ps.ndim != 1 or ps.shape != pv.shape:
        raise InputError(
            f"profile {name!r}: s and speed must be 1-D of equal length, got {ps.shape} "
            f"and {pv.shape}"
        )
    return ps, pv


# --------------------------------------------------------------------------- motions


def phase_plane(
    s: Any,
    sd: Any,
    sd_max: Any,
    *,
    conservative: Any | None = None,
    ax: Axes | None = None,
    s_units: str = "rad",
    title: str | None = None,
) -> Axes:
    """The phase plane of a path: path speed ds/dt over the path parameter s, with the
    exact speed limit (the maximum velocity curve of the available wrench set W), the exact
    time-optimal profile and, optionally, the conservative one of eq. (21).

    Parameters
    ----------
    s : array, shape (n,) — path parameter, increasing.
    sd : array, shape (n,) — the exact profile (:attr:`cablecap.timeopt.TimeOptimal.sd`).
    sd_max : array, shape (n,) — the exact limit curve; ``inf`` where no facet of W
        bounds the speed (not drawn there).
    conservative : array, shape (n,), optional — the conservative profile's ds/dt.
    ax : Axes to draw on; a new figure when None.
    s_units : units of s (``"rad"``, ``"m"``, ...), for the axis labels.
    title : optional title.

    Returns
    -------
    The Axes. Speeds above the limit curve, where W cannot hold the motion at any path
    acceleration, are grey and hatched.
    """
    s_arr, exact = _profile_arrays(s, sd, "exact")
    _, limit = _profile_arrays(s, sd_max, "sd_max")
    curves = [exact]
    if conservative is not None:
        curves.append(_profile_arrays(s, conservative, "conservative")[1])
    ax = _new_ax(ax, (6.4, 4.6))
    finite = np.isfinite(limit)
    # A view tall enough for both profiles and the limit where it binds; above it the
    # limit curve leaves the axes (it may reach inf where nothing bounds the speed).
    top = 1.25 * max(float(np.nanmax(c)) for c in curves)
    if finite.any():
        top = max(top, 1.05 * float(np.min(limit[finite])))
    top = top if top > 0 else 1.0
    ceiling = np.where(finite, np.minimum(limit, top), top)
    ax.fill_between(
        s_arr,
        ceiling,
        top,
        where=finite & (limit < top),
        facecolor="0.85",
        hatch="//",
        edgecolor="0.6",
        lw=0.0,
        label=r"$\dot s > \dot s_{\max}$: outside W",
        gid="infeasible",
    )
    ax.plot(
        s_arr,
        np.where(finite, limit, np.nan),
        color="k",
        lw=2,
        label=r"exact limit $\dot s_{\max}(s)$",
        gid="limit",
    )
    ax.plot(s_arr, exact, color="#d62728", lw=2, label="time-optimal (exact W)", gid="exact")
    if conservative is not None:
        ax.plot(
            s_arr,
            curves[1],
            color="#1f77b4",
            lw=2,
            ls="--",
            label="conservative (eq. 21)",
            gid="conservative",
        )
    ax.set_xlim(s_arr[0], s_arr[-1])
    ax.set_ylim(0.0, top)
    ax.set_xlabel(f"path parameter s [{units_text(s_units)}]" if s_units else "path parameter s")
    ax.set_ylabel(r"path speed $\dot s$" + (f" [{s_units}/s]" if s_units else ""))
    ax.grid(True, alpha=0.3)
    _legend_below(ax, list(ax.get_legend_handles_labels()[0]))
    if title is not None:
        ax.set_title(title)
    return ax


def tension_profiles(
    t: Any,
    forces: Any,
    f_min: Any,
    f_max: Any,
    *,
    ax: Axes | None = None,
    cables: Sequence[str] | None = None,
    title: str | None = None,
) -> Axes:
    """Cable forces over time with their bounds.

    Parameters
    ----------
    t : array, shape (n,) — times, s, non-decreasing; points at non-finite times (a
        motion that stalls) are not drawn.
    forces : array, shape (n, m) — cable forces, N (NaN where none were found).
    f_min, f_max : array, shape (n, m) or (m,) — the bounds, pose-dependent or not.
    ax : Axes to draw on; a new figure when None.
    cables : names of the m cables (default ``cable 1`` ...).
    title : optional title.

    Returns
    -------
    The Axes: one solid line per cable and its bounds (f_min dotted, f_max dashed) in the
    same colour; bounds shared by every cable are drawn once, in black.
    """
    t_arr = np.asarray(t, dtype=float)
    f = np.asarray(forces, dtype=float)
    if t_arr.ndim != 1 or f.ndim != 2 or f.shape[0] != t_arr.size:
        raise InputError(f"t (n,) and forces (n, m) do not match: {t_arr.shape}, {f.shape}")
    try:
        lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), f.shape) for b in (f_min, f_max))
    except ValueError:
        raise InputError(f"f_min and f_max must broadcast to forces' shape {f.shape}") from None
    names = list(cables) if cables is not None else [f"cable {j + 1}" for j in range(f.shape[1])]
    if len(names) != f.shape[1]:
        raise InputError(f"cables: {f.shape[1]} names needed, got {len(names)}")
    keep = np.isfinite(t_arr)
    t_arr, f, lo, hi = t_arr[keep], f[keep], lo[keep], hi[keep]
    ax = _new_ax(ax, (6.4, 4.6))
    colors = [f"C{j % 10}" for j in range(f.shape[1])]
    for j, name in enumerate(names):
        ax.plot(t_arr, f[:, j], color=colors[j], lw=2, label=name, gid=f"force:{name}")
    for bound, word, style in ((lo, "f_min", ":"), (hi, "f_max", "--")):
        if np.all(bound == bound[:, :1]):
            ax.plot(t_arr, bound[:, 0], color="k", lw=1.2, ls=style, label=word, gid=word)
        else:
            for j, name in enumerate(names):
                ax.plot(
                    t_arr,
                    bound[:, j],
                    color=colors[j],
                    lw=1,
                    ls=style,
                    label=f"{word} ({name})",
                    gid=f"{word}:{name}",
                )
    if t_arr.size:
        ax.set_xlim(t_arr[0], t_arr[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("cable force [N]")
    ax.grid(True, alpha=0.3)
    _legend_below(ax, list(ax.get_legend_handles_labels()[0]))
    if title is not None:
        ax.set_title(title)
    return ax


# --------------------------------------------------------------------------- Figs. 13-15


def _default_levels(da: xr.DataArray, along: str, boolean: bool, count: int = 6) -> np.ndarray:
    """``count`` evenly spaced indices along ``along`` among slices that hold data."""
    other = [d for d in da.dims if d != along]
    if boolean:
        has = np.asarray(da.astype(bool).any(dim=other).values)
    else:
        with np.errstate(invalid="ignore"):
            has = np.asarray((da > 0).any(dim=other).values)
    candidates = np.flatnonzero(has)
    if candidates.size == 0:
        candidates = np.arange(da.sizes[along])
    picks = np.linspace(0, candidates.size - 1, min(count, candidates.size))
    return candidates[np.unique(np.round(picks).astype(int))]


def slices(
    da: xr.DataArray,
    *,
    along: str = "z",
    at: Sequence[float] | None = None,
    axes: Any = None,
    ncols: int = 3,
    title: str | None = None,
    cmap: str | Colormap = "viridis",
    boolean: bool = False,
) -> np.ndarray:
    """Slices of a 3-D result at several values of one coordinate (Figs. 13-15).

    Parameters
    ----------
    da : DataArray, 3-D, one dim named ``along``; the other two (in ``da.dims`` order) are
        the panels' x and y axes.
    along : the sliced coordinate.
    at : values of ``along`` (its units; nearest grid value taken); default six evenly
        spaced grid values among those whose slice holds data (a positive value, or a
        True for booleans).
    axes : Axes to draw on, any shape with at least ``len(at)`` of them; a new figure of
        ``ncols`` columns when None. Spare axes are hidden.
    ncols : columns of a new figure.
    title : figure title.
    cmap : colour map of a float metric; NaN and non-positive values are grey.
    boolean : draw a condition (inside / outside) instead of a float metric.

    Returns
    -------
    ndarray of Axes (the given or created shape). All panels share one colour scale and
    one colour bar; panel titles read ``"z = 0.30 m"``.
    """
    if along not in da.dims:
        raise InputError(f"{along!r} is not a dimension of the DataArray (dims {da.dims})")
    if da.ndim != 3:
        raise InputError(f"slices needs a 3-D DataArray, got dims {da.dims}")
    coord = _Coord(da, along)
    if at is None:
        index = _default_levels(da, along, boolean)
    else:
        wanted = np.atleast_1d(np.asarray(at, dtype=float))
        if wanted.size == 0 or not np.all(np.isfinite(wanted)):
            raise InputError("at must hold finite values")
        grid = np.asarray(da[along].values, dtype=float)
        index = np.array([int(np.abs(grid - w).argmin()) for w in wanted])
    n = len(index)
    if n == 0:
        raise InputError(f"no values of {along!r} to slice at")
    created = axes is None
    if axes is None:
        import matplotlib.pyplot as plt

        ncols = max(1, min(int(ncols), n))
        nrows = math.ceil(n / ncols)
        _, axes = plt.subplots(
            nrows,
            ncols,
            figsize=(3.2 * ncols + 1.2, 3.0 * nrows + 0.6),
            layout="constrained",
            squeeze=False,
            sharex=True,
            sharey=True,
        )
    grid_axes = np.asarray(axes, dtype=object)
    flat = grid_axes.ravel()
    if flat.size < n:
        raise InputError(f"{n} slices need at least {n} axes, got {flat.size}")
    panels = [da.isel({along: int(i)}) for i in index]
    top = 1.0
    if not boolean:
        tops = [float(_positive(p.values).max()) for p in panels if _positive(p.values).count()]
        top = max(tops) if tops else 1.0
    mappables: list[ScalarMappable] = []
    for axis, panel, i in zip(flat, panels, index, strict=False):
        cx, cy = _map_coords(panel)
        if boolean:
            mappables.append(_condition_mesh(axis, panel, cx, cy))
        else:
            mesh = axis.pcolormesh(
                cx.cells(),
                cy.cells(),
                _positive(_cell_values(panel, cx, cy)),
                cmap=_blank_cmap(cmap),
                vmin=0.0,
                vmax=top,
                shading="nearest",
                rasterized=True,
            )
            mappables.append(mesh)
        _finish_map(axis, cx, cy)
        value = coord.values[int(i)]
        axis.set_title(f"{along} = {value:.2f} {coord.units}".rstrip())
    for axis in flat[n:]:
        axis.set_visible(False)
    used = list(flat[:n])
    if created:
        # Panels of the grid made here share x and y: tick labels on the outer ones only.
        for axis in used:
            axis.label_outer()
    fig = _figure(flat[0])
    # One scale for all panels (vmin, vmax fixed above), so any panel's mesh serves.
    mappable = mappables[-1]
    name = str(da.name) if da.name is not None else "value"
    if boolean:
        _condition_colorbar(fig, mappable, used, _short_name(da))
    else:
        fig.colorbar(mappable, ax=used, label=_label(da.attrs, name, width=40), shrink=0.9)
    if title is not None:
        fig.suptitle(title)
    return grid_axes


# --------------------------------------------------------------------------- output


def save(fig: Figure, path_without_suffix: str | Path) -> tuple[Path, Path]:
    """Write ``fig`` as ``<path>.png`` (150 dpi) and ``<path>.pdf``, creating the folder.

    Returns the two paths (png, pdf). The suffixes are appended, not substituted, so a
    name with dots (``fig6.sw``) keeps them.
    """
    base = Path(path_without_suffix)
    base.parent.mkdir(parents=True, exist_ok=True)
    png, pdf = Path(f"{base}.png"), Path(f"{base}.pdf")
    # A tight box keeps legends placed outside the axes on the page.
    fig.savefig(png, dpi=150, bbox_inches="tight")
    fig.savefig(pdf, bbox_inches="tight")
    return png, pdf
