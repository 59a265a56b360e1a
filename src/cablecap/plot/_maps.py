"""Maps over two coordinates: boolean conditions (Fig. 6), float metrics with paths (Figs.
8, 10), the capability map over path and speed (Fig. 9) and slices of 3-D results (Figs.
13-15)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

from .._errors import InputError
from ..registry import readable
from ..workspace import components, volume_fraction

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure
from . import _style as style
from ._style import (
    axis_label,
    blank_cmap,
    figure_of,
    legend_below,
    new_ax,
    positive_values,
    title_number,
    units_text,
)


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
    cmap = ListedColormap(list(style.CONDITION_COLORS))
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
    ax = new_ax(ax)
    mesh = _condition_mesh(ax, da, cx, cy)
    name = _short_name(da)
    _condition_colorbar(figure_of(ax), mesh, ax, name)
    _finish_map(ax, cx, cy)
    fraction = volume_fraction(da)
    n = components(da)
    head = name if title is None else title
    regions = f"{n} connected region" + ("" if n == 1 else "s")
    summary = f"{100 * fraction:.1f} % of poses, {regions}"
    ax.set_title(f"{head}: {summary}" if head else summary)
    return ax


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
        color = style.PATH_COLORS[k % len(style.PATH_COLORS)]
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
    ax = new_ax(ax)
    values = positive_values(_cell_values(da, cx, cy))
    top = float(values.max()) if values.count() else 1.0
    mesh = ax.pcolormesh(
        cx.cells(),
        cy.cells(),
        values,
        cmap=blank_cmap(cmap),
        vmin=0.0,
        vmax=top,
        shading="nearest",
        rasterized=True,
    )
    name = _short_name(da) if da.name is not None else "value"
    figure_of(ax).colorbar(mesh, ax=ax, label=axis_label(da.attrs, name))
    from matplotlib.patches import Patch

    handles: list[Any] = [Patch(color=style.BLANK_COLOR, label=f"{name} \u2264 0 or undefined")]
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
            Line2D([], [], ls="none", marker="o", color="w", mec="k", label=style.STARTS),
            Line2D([], [], ls="none", marker="s", color="w", mec="k", label=style.ENDS),
            *handles,
        ]
    legend_below(ax, handles)
    _finish_map(ax, cx, cy)
    if title is None:
        title = _default_title(da, cx, cy, name)
    ax.set_title(title)
    return ax


def _default_title(da: xr.DataArray, cx: _Coord, cy: _Coord, name: str) -> str:
    values = np.asarray(da.transpose(cx.dim, cy.dim).values, dtype=float)
    if not np.any(np.isfinite(values)):
        return f"{name}: no values"
    i, j = np.unravel_index(np.nanargmax(values), values.shape)
    units = units_text(readable(str(da.attrs.get("units", ""))))
    where = f"({title_number(cx.values[i])}, {title_number(cy.values[j])}) {cx.units}"
    return f"{name}: max {values[i, j]:.4g} {units} at {where}"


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
    ax = new_ax(ax)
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
        figure_of(ax).colorbar(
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
        Patch(facecolor="0.8", hatch="//", label=style.NEGATIVE_LABEL),
    ]
    if profile is not None:
        ps, pv = (np.asarray(p, dtype=float) for p in profile)
        if ps.shape != pv.shape or ps.ndim != 1:
            raise InputError(
                f"profile s and v must be 1-D of equal length, got {ps.shape} and {pv.shape}"
            )
        (line,) = ax.plot(ps, pv, color="#d62728", lw=2, label=profile_label, gid="profile")
        handles.append(line)
    legend_below(ax, handles, ncol=2)
    ax.set_xlim(s_arr[0], s_arr[-1])
    ax.set_ylim(v_arr[0], v_arr[-1])
    ax.set_xlabel("path parameter s [-]")
    ax.set_ylabel(r"joint speed $\|\dot{\mathbf{q}}\|$ [rad/s]")
    if title is not None:
        ax.set_title(title)
    return ax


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
        tops = [
            float(positive_values(p.values).max())
            for p in panels
            if positive_values(p.values).count()
        ]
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
                positive_values(_cell_values(panel, cx, cy)),
                cmap=blank_cmap(cmap),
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
    fig = figure_of(flat[0])
    # One scale for all panels (vmin, vmax fixed above), so any panel's mesh serves.
    mappable = mappables[-1]
    name = str(da.name) if da.name is not None else "value"
    if boolean:
        _condition_colorbar(fig, mappable, used, _short_name(da))
    else:
        fig.colorbar(mappable, ax=used, label=axis_label(da.attrs, name, width=40), shrink=0.9)
    if title is not None:
        fig.suptitle(title)
    return grid_axes
