"""Motions along paths: quantities along several paths (Fig. 11), speed profiles over a
drawn map, the phase plane with its limit curve, and cable forces over time."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
from ._style import PATH_COLORS, legend_below, new_ax, units_text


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
    ax = new_ax(ax, (6.4, 4.0))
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
    legend_below(ax, [*handles, line], ncol=2)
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
    ax = new_ax(ax, (6.4, 4.6))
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
    return _finish(ax, title)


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
    t_arr, f = _series(t, forces, "forces (n, m)")
    try:
        lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), f.shape) for b in (f_min, f_max))
    except ValueError:
        raise InputError(f"f_min and f_max must broadcast to forces' shape {f.shape}") from None
    names = list(cables) if cables is not None else [f"cable {j + 1}" for j in range(f.shape[1])]
    if len(names) != f.shape[1]:
        raise InputError(f"cables: {f.shape[1]} names needed, got {len(names)}")
    keep = np.isfinite(t_arr)
    t_arr, f, lo, hi = t_arr[keep], f[keep], lo[keep], hi[keep]
    ax = new_ax(ax, (6.4, 4.6))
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
    return _finish(ax, title)


def tracking_error(
    t: Any,
    error: Any,
    coordinates: Sequence[str],
    unit: str,
    *,
    ax: Axes | None = None,
    title: str | None = None,
) -> Axes:
    """The tracking error of a closed-loop motion (:func:`cablecap.track`) over time.

    Parameters
    ----------
    t : array, shape (n,) — time, s.
    error : array, shape (n, d) — ``q - q_ref`` per coordinate.
    coordinates : the d coordinates' names.
    unit : the error's unit (``"m"``, ``"rad"``, or a phrase for mixed coordinates).
    ax : Axes to draw on (default: a new figure).
    title : optional title.

    Returns
    -------
    The Axes: one line per coordinate and the error's 2-norm dashed in black.
    """
    t_arr, e = _series(t, error, "error (n, d)")
    if len(coordinates) != e.shape[1]:
        raise InputError(f"coordinates: {e.shape[1]} names needed, got {len(coordinates)}")
    ax = new_ax(ax, (6.4, 4.8))
    for j, name in enumerate(coordinates):
        ax.plot(t_arr, e[:, j], lw=1.5, label=f"error {name}")
    ax.plot(t_arr, np.linalg.norm(e, axis=1), "k--", lw=1.2, label="||error||")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"tracking error q - q_ref [{units_text(unit)}]")
    return _finish(ax, title)


def _series(t: Any, values: Any, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``t (n,)`` and ``values (n, k)`` as float arrays, or :class:`InputError` saying
    that they do not match (``what`` names the values and their shape)."""
    t_arr, v = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    if t_arr.ndim != 1 or v.ndim != 2 or v.shape[0] != t_arr.size:
        raise InputError(f"t (n,) and {what} do not match: {t_arr.shape}, {v.shape}")
    return t_arr, v


def _finish(ax: Axes, title: str | None) -> Axes:
    """A light grid, the legend below the plot, the title."""
    ax.grid(True, alpha=0.3)
    legend_below(ax, list(ax.get_legend_handles_labels()[0]))
    if title is not None:
        ax.set_title(title)
    return ax
