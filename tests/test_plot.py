"""Plot helpers on tiny synthetic results: returned axes, artists drawn, seams, files."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: before pyplot is imported anywhere below

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colorbar import Colorbar  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from cablecap import plot  # noqa: E402
from cablecap._errors import InputError  # noqa: E402

STEP = np.deg2rad(30)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _angle(name: str) -> tuple[str, np.ndarray, dict]:
    values = -np.pi + STEP * np.arange(12)  # [-180, 180) deg at 30 deg, as make_grid gives
    return (name, values, {"units": "rad", "periodic": 1, "step": STEP})


def planar(kind: str = "float") -> xr.DataArray:
    """12 x 12 periodic joint grid; a float metric with a non-positive region or a bool."""
    coords = {"q1": _angle("q1"), "q2": _angle("q2")}
    q1, q2 = np.meshgrid(coords["q1"][1], coords["q2"][1], indexing="ij")
    value = 100 * np.cos(q1) + 10 * np.sin(q2)
    if kind == "bool":
        return xr.DataArray(
            np.abs(q1) < np.deg2rad(75),  # q1 in -60 .. 60 deg: 5 of 12 rows, one region
            dims=("q1", "q2"),
            coords=coords,
            name="sw",
            attrs={"long_name": "Static workspace: SEACM >= 0 (eq. 18)", "units": "1"},
        )
    value[0, 0] = np.nan
    return xr.DataArray(
        value,
        dims=("q1", "q2"),
        coords=coords,
        name="seacm",
        attrs={"long_name": "SEACM", "units": "rad/s^2"},
    )


def spatial(kind: str = "float") -> xr.DataArray:
    """5 x 4 x 8 metric grid in metres; z = 0 and z = 0.35 hold no positive value."""
    x, y, z = np.linspace(0, 1, 5), np.linspace(0, 0.6, 4), np.linspace(0, 0.7, 8)
    coords = {
        n: (n, v, {"units": "m", "periodic": 0, "step": float(v[1] - v[0])})
        for n, v in (("x", x), ("y", y), ("z", z))
    }
    coords["a"] = ((), 0.0, {"units": "rad", "periodic": 0, "step": 0.0})
    xx, yy, zz = np.meshgrid(x, y, z, indexing="ij")
    value = 5.0 - 10 * (xx - 0.5) ** 2 - yy + zz
    value[:, :, 0] = -1.0
    value[:, :, 3] = np.nan
    if kind == "bool":
        return xr.DataArray(
            value > 4.5, dims=("x", "y", "z"), coords=coords, name="wcw", attrs={"units": "1"}
        )
    return xr.DataArray(
        value,
        dims=("x", "y", "z"),
        coords=coords,
        name="mcs",
        attrs={"long_name": "Maximum controllable speed", "units": "m/s"},
    )


def colorbars(fig) -> list[Colorbar]:
    found = []
    for ax in fig.axes:
        for artist in [*ax.collections, *ax.images]:
            cb = getattr(artist, "colorbar", None)
            if cb is not None and cb not in found:
                found.append(cb)
    return found


def lines_with(ax: Axes, prefix: str) -> list:
    return [ln for ln in ax.get_lines() if str(ln.get_gid()).startswith(prefix)]


def longest_segment(line) -> float:
    xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    return float(np.nanmax(steps))


# --------------------------------------------------------------------------- condition_map


def test_condition_map_returns_given_axes_with_colorbar_and_fraction():
    fig, ax = plt.subplots()
    got = plot.condition_map(planar("bool"), ax=ax, title="(a) SW")
    assert got is ax
    assert ax.get_title() == "(a) SW: 41.7 % of poses, 1 connected region"
    (cbar,) = colorbars(fig)
    labels = [t.get_text() for t in cbar.ax.get_yticklabels()]
    assert labels == ["outside", "in SW"]
    # Degrees on both axes, exactly one period shown.
    assert ax.get_xlim() == pytest.approx((-180, 180))
    assert ax.get_ylim() == pytest.approx((-180, 180))
    assert ax.get_xlabel() == "q1 [deg]" and ax.get_ylabel() == "q2 [deg]"


def test_condition_map_creates_axes_and_counts_regions():
    da = planar("bool")
    # Two bands that do not touch, even across the seam: two regions.
    da = da.copy(data=np.zeros(da.shape, dtype=bool))
    da[1:3, :] = True
    da[6:8, :] = True
    ax = plot.condition_map(da)
    assert isinstance(ax, Axes)
    assert ax.get_title() == "SW: 33.3 % of poses, 2 connected regions"
    mesh = ax.collections[0]
    assert set(np.unique(np.asarray(mesh.get_array()))) == {0.0, 1.0}


def test_condition_map_refuses_3d():
    with pytest.raises(InputError, match="2-D"):
        plot.condition_map(spatial("bool"))


# --------------------------------------------------------------------------- metric_map


def test_metric_map_masks_non_positive_and_labels_colorbar():
    fig, ax = plt.subplots()
    da = planar()
    assert plot.metric_map(da, ax=ax) is ax
    mesh = ax.collections[0]
    shown = np.ma.asarray(mesh.get_array())
    # Periodic axes repeat the first row and column so the map reaches +180 deg.
    assert shown.shape == (13, 13)
    cells = shown[:12, :12]
    expected = ~(da.values.T > 0)  # NaN and <= 0 both blank
    np.testing.assert_array_equal(np.ma.getmaskarray(cells), expected)
    assert mesh.norm.vmin == 0.0 and mesh.norm.vmax == pytest.approx(np.nanmax(da.values))
    (cbar,) = colorbars(fig)
    assert cbar.ax.get_ylabel() == "SEACM [rad/s$^{2}$]"
    assert ax.get_title().startswith("SEACM: max 110 rad/s$^{2}$ at (0, 90) deg")


def test_metric_map_draws_each_path_with_start_and_end():
    path1 = np.deg2rad([[-60, 120], [0, 0], [60, -120]])
    path2 = np.deg2rad([[-60, 120], [-30, 150]])
    ax = plot.metric_map(planar(), paths={"Path 1": path1, "Path 2": path2})
    assert isinstance(ax, Axes)
    assert [ln.get_label() for ln in lines_with(ax, "path:")] == ["Path 1", "Path 2"]
    assert len(lines_with(ax, "path-start:")) == 2
    assert len(lines_with(ax, "path-end:")) == 2
    (start,) = lines_with(ax, "path-start:Path 1")
    (end,) = lines_with(ax, "path-end:Path 1")
    assert (start.get_xdata()[0], start.get_ydata()[0]) == pytest.approx((-60, 120))
    assert (end.get_xdata()[0], end.get_ydata()[0]) == pytest.approx((60, -120))
    legend = ax.get_legend()
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[:4] == ["Path 1", "Path 2", plot.STARTS, plot.ENDS]
    # Each path's markers are in its own colour, and its legend entry shows that colour
    # with a marker; the paths share their start, so the later marker is smaller (nested).
    for k, name in enumerate(("Path 1", "Path 2")):
        (line,) = lines_with(ax, f"path:{name}")
        for what in ("start", "end"):
            (marker,) = lines_with(ax, f"path-{what}:{name}")
            assert marker.get_color() == line.get_color() == plot.PATH_COLORS[k]
        handle = legend.legend_handles[k]
        assert handle.get_color() == plot.PATH_COLORS[k] and handle.get_marker() == "o"
    sizes = [lines_with(ax, f"path-start:{n}")[0].get_markersize() for n in ("Path 1", "Path 2")]
    assert sizes[0] > sizes[1]


def test_metric_map_breaks_paths_at_the_seam():
    # 170 deg -> -170 deg is a 20 deg step across the seam, not 340 deg back across the plot.
    q1 = np.deg2rad(np.linspace(170, 190, 5))
    q1 = (q1 + np.pi) % (2 * np.pi) - np.pi
    crossing = np.column_stack([q1, np.full(5, 0.3)])
    ax = plot.metric_map(planar(), paths={"p": crossing})
    (line,) = lines_with(ax, "path:p")
    x = np.asarray(line.get_xdata(), dtype=float)
    assert np.isnan(x).any()
    assert longest_segment(line) <= 180.0
    # The line runs to the seam on both sides.
    assert np.nanmax(x) == pytest.approx(180.0) and np.nanmin(x) == pytest.approx(-180.0)


def test_seam_breaking_on_both_axes_and_unwrapped_input():
    # Unwrapped input (q2 from 150 to 210 deg) is folded into the plot and broken once.
    q = np.deg2rad(np.column_stack([np.linspace(-170, -190, 7), np.linspace(150, 210, 7)]))
    ax = plot.metric_map(planar(), paths={"p": q})
    (line,) = lines_with(ax, "path:p")
    x = np.asarray(line.get_xdata(), dtype=float)
    y = np.asarray(line.get_ydata(), dtype=float)
    assert longest_segment(line) <= 180.0
    assert np.all((x[np.isfinite(x)] >= -180) & (x[np.isfinite(x)] <= 180))
    assert np.all((y[np.isfinite(y)] >= -180) & (y[np.isfinite(y)] <= 180))
    assert np.isnan(x).sum() == 2  # one break per axis crossed
    (end,) = lines_with(ax, "path-end:p")
    assert (end.get_xdata()[0], end.get_ydata()[0]) == pytest.approx((170, -150))


def test_paths_on_a_non_periodic_map_are_not_broken():
    da = spatial().isel(z=5)
    pts = np.array([[0.0, 0.0], [1.0, 0.6]])
    ax = plot.metric_map(da, paths={"diagonal": pts})
    (line,) = lines_with(ax, "path:diagonal")
    assert not np.isnan(np.asarray(line.get_xdata(), dtype=float)).any()
    assert ax.get_xlabel() == "x [m]"


def test_metric_map_refuses_bad_paths():
    with pytest.raises(InputError, match="shape"):
        plot.metric_map(planar(), paths={"p": np.zeros((3, 3))})


# --------------------------------------------------------------------------- acceleration_set

SQUARE = np.array([[-3.0, -2.0], [4.0, -2.0], [4.0, 5.0], [-3.0, 5.0]])


def test_acceleration_set_draws_set_circles_and_origin():
    fig, ax = plt.subplots()
    got = plot.acceleration_set(SQUARE, seacm=2.0, kappa=0.1, speeds=(1.0, 3.0), ax=ax)
    assert got is ax
    (poly,) = [p for p in ax.patches if isinstance(p, Polygon)]
    np.testing.assert_allclose(poly.get_xy()[:4], SQUARE)
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(circles) == 3
    capability = [c for c in circles if c.get_gid() == "capability"]
    coriolis = [c for c in circles if str(c.get_gid()).startswith("coriolis")]
    assert [c.radius for c in capability] == [2.0]
    assert [c.radius for c in coriolis] == pytest.approx([0.1, 0.9])  # kappa v^2
    assert all(c.get_linestyle() == "--" for c in coriolis)
    assert all(c.center == (0.0, 0.0) for c in circles)
    assert len(lines_with(ax, "origin")) == 1
    assert ax.get_aspect() == 1.0
    assert "rad/s$^2$" in ax.get_xlabel() and "ddot{q}_1" in ax.get_xlabel()
    # The whole set is in view.
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 <= -3 and x1 >= 4 and y0 <= -2 and y1 >= 5


def test_acceleration_set_without_ax_and_without_capability():
    ax = plot.acceleration_set(SQUARE, seacm=-0.5)
    assert isinstance(ax, Axes)
    assert not [p for p in ax.patches if isinstance(p, Circle)]
    assert "outside the SW" in ax.get_title()


def test_acceleration_set_needs_kappa_for_speeds():
    with pytest.raises(InputError, match="kappa"):
        plot.acceleration_set(SQUARE, seacm=1.0, speeds=(1.0,))
    with pytest.raises(InputError, match="shape"):
        plot.acceleration_set(np.zeros((4, 3)), seacm=1.0)


# --------------------------------------------------------------------------- capability_map


def _rho() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    s = np.linspace(0, 1, 21)
    v = np.linspace(0, 4, 17)
    seacm = 10 + 5 * np.sin(np.pi * s)
    kappa = np.full_like(s, 1.0)
    return s, v, seacm[:, None] - kappa[:, None] * v[None, :] ** 2  # eq. (21)


def test_capability_map_zero_contour_negative_region_and_profile():
    fig, ax = plt.subplots()
    s, v, rho = _rho()
    got = plot.capability_map(s, v, rho, ax=ax, title="Path 1", profile=(s, 2 + 0 * s))
    assert got is ax
    sets = {c.get_gid(): c for c in ax.collections if isinstance(c, ContourSet)}
    assert list(sets["zero"].levels) == [0.0]
    assert sets["negative"].levels[-1] == 0.0 and sets["negative"].hatches == ["//"]
    assert len(colorbars(fig)) == 1
    assert len(lines_with(ax, "profile")) == 1
    assert ax.get_xlim() == (0.0, 1.0) and ax.get_ylim() == (0.0, 4.0)
    assert ax.get_title() == "Path 1"


def test_capability_map_round_even_colorbar_ticks_and_legend() -> None:
    """The colour bar's ticks are round and evenly spaced (not the maximum, 15.0 here);
    the legend says what the hatched region is and names the profile."""
    fig, ax = plt.subplots()
    s, v, rho = _rho()
    plot.capability_map(s, v, rho, ax=ax, profile=(s, 2 + 0 * s), profile_label="eq. (21)")
    (cbar,) = colorbars(fig)
    ticks = np.asarray(cbar.get_ticks(), dtype=float)
    assert ticks[0] == 0.0 and len(ticks) >= 3
    steps = np.diff(ticks)
    np.testing.assert_allclose(steps, steps[0])
    assert steps[0] in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0)  # MaxNLocator's round steps
    np.testing.assert_allclose(ticks / steps[0], np.round(ticks / steps[0]))
    # An unround maximum gets no tick of its own (Fig. 9 had 118.1 above 105.0, ...).
    fig2, ax2 = plt.subplots()
    plot.capability_map(s, v, rho * (118.1 / 15.0), ax=ax2)
    (cbar2,) = colorbars(fig2)
    ticks2 = np.asarray(cbar2.get_ticks(), dtype=float)
    assert 118.1 not in ticks2 and np.ptp(np.diff(ticks2)) < 1e-9 and ticks2.max() <= 118.1
    assert "[rad/s$^2$]" in cbar.ax.get_ylabel()
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert plot.NEGATIVE_LABEL in texts and "not certified by eq. (21)" in plot.NEGATIVE_LABEL
    assert "eq. (21)" in texts
    plot.overlay_profile(ax, s, 3 + 0 * s, label="exact")
    assert [t.get_text() for t in ax.get_legend().get_texts()][-1] == "exact"
    assert ax.get_xlabel() == "path parameter s [-]" and "[rad/s]" in ax.get_ylabel()


def test_capability_map_all_positive_has_no_zero_contour():
    s, v, rho = _rho()
    ax = plot.capability_map(s, v, rho - rho.min() + 1.0)
    assert isinstance(ax, Axes)
    gids = [c.get_gid() for c in ax.collections if isinstance(c, ContourSet)]
    assert "zero" not in gids and "negative" not in gids


def test_capability_map_checks_shapes():
    s, v, rho = _rho()
    with pytest.raises(InputError, match="len"):
        plot.capability_map(s, v, rho.T)


# --------------------------------------------------------------------------- path_profiles


def test_path_profiles_one_line_per_path():
    s = np.linspace(0, 1, 11)
    profiles = {"Path 1": (s, s**2), "Path 2": (s, 1 - s)}
    fig, ax = plt.subplots()
    assert plot.path_profiles(profiles, ax=ax, ylabel="MCS [rad/s]") is ax
    assert [ln.get_label() for ln in lines_with(ax, "profile:")] == ["Path 1", "Path 2"]
    assert ax.get_ylabel() == "MCS [rad/s]"
    assert ax.get_xlim() == (0.0, 1.0)
    new = plot.path_profiles(profiles, title="t")
    assert isinstance(new, Axes) and new.get_title() == "t"
    with pytest.raises(InputError):
        plot.path_profiles({"bad": (s, s[:-1])})


# --------------------------------------------------------------------------- slices


def test_tracking_error_one_line_per_coordinate_and_the_norm_with_units() -> None:
    t = np.linspace(0.0, 1.0, 11)
    error = np.stack([np.sin(t), -t], axis=1)
    ax = plot.tracking_error(t, error, ["x", "theta"], "m or rad", title="demo")
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["error x", "error theta", "||error||"]
    np.testing.assert_allclose(lines[2].get_ydata(), np.hypot(np.sin(t), t))
    assert ax.get_xlabel() == "time t [s]"
    assert ax.get_ylabel().endswith("[m or rad]")
    with pytest.raises(InputError, match="coordinates: 2 names needed"):
        plot.tracking_error(t, error, ["x"], "m")
    with pytest.raises(InputError, match="do not match"):
        plot.tracking_error(t[:-1], error, ["x", "theta"], "m")
    plt.close("all")


def test_slices_default_levels_share_one_scale_and_colorbar():
    da = spatial()
    axes = plot.slices(da, title="MCS slices")
    assert axes.shape == (2, 3)
    titles = [ax.get_title() for ax in axes.flat]
    # Six of the eight heights, skipping z = 0 (all <= 0) and z = 0.3 (all NaN).
    assert titles == [f"z = {z:.2f} m" for z in (0.1, 0.2, 0.4, 0.5, 0.6, 0.7)]
    meshes = [ax.collections[0] for ax in axes.flat]
    top = float(np.nanmax(da.values))
    assert all(m.norm.vmin == 0.0 and m.norm.vmax == pytest.approx(top) for m in meshes)
    fig = axes.flat[0].figure
    assert len(colorbars(fig)) == 1
    assert fig.get_suptitle() == "MCS slices"
    assert all(ax.get_aspect() == 1.0 for ax in axes.flat)


def test_slices_on_given_axes_at_nearest_values_boolean():
    fig, given = plt.subplots(1, 4)
    got = plot.slices(spatial("bool"), at=[0.21, 0.5], axes=given, boolean=True)
    assert got.shape == (4,) and all(a is b for a, b in zip(got, given, strict=True))
    assert [ax.get_title() for ax in given[:2]] == ["z = 0.20 m", "z = 0.50 m"]
    assert [ax.get_visible() for ax in given] == [True, True, False, False]
    (cbar,) = colorbars(fig)
    assert [t.get_text() for t in cbar.ax.get_yticklabels()] == ["outside", "in WCW"]


def test_slices_spell_out_mixed_units() -> None:
    """A metric of a robot with m and rad coordinates (units "m/s^2 | rad/s^2", the
    spatial robot's SEACM of Fig. 13) reads "m/s^2 and rad/s^2, mixed" on its colour bar."""
    da = spatial()
    da.attrs.update(long_name="SEACM", units="m/s^2 | rad/s^2")
    axes = plot.slices(da, at=[0.1, 0.2])
    (cbar,) = colorbars(axes.flat[0].get_figure())
    assert cbar.ax.get_ylabel() == "SEACM [m/s$^{2}$ and rad/s$^{2}$, mixed]"
    ax = plot.metric_map(da.isel(z=5))
    assert "m/s$^{2}$ and rad/s$^{2}$, mixed" in ax.get_title()


def test_slices_hides_spare_panels_and_checks_inputs():
    axes = plot.slices(spatial(), ncols=4)
    assert axes.shape == (2, 4)
    assert [ax.get_visible() for ax in axes.flat] == [True] * 6 + [False] * 2
    with pytest.raises(InputError, match="axes"):
        plot.slices(spatial(), axes=plt.subplots(1, 2)[1])
    with pytest.raises(InputError, match="dimension"):
        plot.slices(spatial(), along="q")
    with pytest.raises(InputError, match="3-D"):
        plot.slices(spatial().isel(x=0), along="z")


# --------------------------------------------------------------------------- save and hygiene


def test_save_writes_png_and_pdf(tmp_path):
    ax = plot.condition_map(planar("bool"))
    png, pdf = plot.save(ax.figure, tmp_path / "out" / "fig6.sw")
    assert png == tmp_path / "out" / "fig6.sw.png" and pdf == tmp_path / "out" / "fig6.sw.pdf"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 1000


def test_helpers_leave_rcparams_alone_and_print_nothing(capsys):
    before = dict(matplotlib.rcParams)
    s, v, rho = _rho()
    plot.condition_map(planar("bool"))
    plot.metric_map(planar(), paths={"p": np.zeros((2, 2))})
    plot.acceleration_set(SQUARE, 1.0, kappa=0.1, speeds=(1.0,))
    plot.capability_map(s, v, rho)
    plot.path_profiles({"p": (s, s)})
    plot.slices(spatial())
    assert dict(matplotlib.rcParams) == before
    assert capsys.readouterr() == ("", "")
