"""What every figure shares: colours, legend texts, axis labels with units, new axes and
saving as PNG and PDF."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._errors import InputError
from ..registry import readable

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.colors import Colormap
    from matplotlib.figure import Figure
    from numpy.typing import ArrayLike

    from ..model import Robot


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

FIGSIZE = (6.4, 5.0)


def new_ax(ax: Axes | None, figsize: tuple[float, float] = FIGSIZE) -> Axes:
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


def axis_label(attrs: Mapping[str, Any], fallback: str, width: int = 45) -> str:
    """``long_name [units]`` wrapped to ``width`` characters (colour bars are short); a
    mixed unit (``"m/s^2 | rad/s^2"``) reads ``[m/s^2 and rad/s^2, mixed]``
    (:func:`cablecap.registry.readable`)."""
    name = str(attrs.get("long_name", fallback) or fallback)
    units = readable(str(attrs.get("units", "")))
    # Wrap the name only: a mathtext exponent split across lines would not render.
    if len(name) > width:
        name = "\n".join(textwrap.wrap(name, width))
    return f"{name} [{units_text(units)}]" if units not in ("", "1") else name


def positive_values(values: np.ndarray) -> np.ma.MaskedArray:
    """Mask NaN and non-positive values: zero capability is not a colour on the scale."""
    values = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.ma.masked_where(~(values > 0), values)


def blank_cmap(cmap: str | Colormap) -> Colormap:
    import matplotlib as mpl

    base = mpl.colormaps[cmap] if isinstance(cmap, str) else cmap
    return base.with_extremes(bad=BLANK_COLOR)  # a copy: the registered map is untouched


def figure_of(ax: Axes) -> Figure:
    fig = ax.get_figure()
    if fig is None:  # pragma: no cover - an Axes always belongs to a figure
        raise InputError("the Axes is not attached to a figure")
    return fig  # type: ignore[return-value]


def legend_below(ax: Axes, handles: list[Any], ncol: int = 3) -> None:
    """A compact legend under the axes, out of the way of the map or contours."""
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.0, -0.12),
        ncol=ncol,
        fontsize="small",
        frameon=False,
    )


def title_number(x: float) -> str:
    """A grid value for a title: 1e-14 from summing steps is 0."""
    return f"{float(np.round(x, 9)) + 0.0:.4g}"


def legend_proxy(artist: Any) -> Any:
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


def pose_text(robot: Robot, q: ArrayLike, deg: bool = True) -> str:
    """``q1 = 0 deg, q2 = 150 deg``: a pose with its units, angles in degrees when the user
    gave degrees (``q`` holds radians for angles)."""
    parts = []
    for name, unit, v in zip(robot.coordinates, robot.units, np.asarray(q).tolist(), strict=True):
        if deg and unit == "rad":
            v, unit = float(np.rad2deg(v)), "deg"
        parts.append(f"{name} = {float(np.round(v, 4)) + 0.0:g} {unit}")
    return ", ".join(parts)
