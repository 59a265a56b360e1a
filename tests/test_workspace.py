"""Workspaces (cablecap.workspace): grids, the labelled Dataset and its files, and
connected components across periodic seams, against an independent flood fill."""

from __future__ import annotations

import collections
import itertools
import math
import time

import numpy as np
import pytest
import xarray as xr

import cablecap
from cablecap import InputError, metrics
from cablecap.robots import paper_planar, paper_spatial
from cablecap.workspace import (
    MAX_POSES,
    Grid,
    axis_range,
    components,
    evaluate_grid,
    label_components,
    make_grid,
    volume_fraction,
)
from test_mcs import coarse_planar_grid
from test_metrics import planar_grid

PLANAR = paper_planar()
SPATIAL = paper_spatial()

# --------------------------------------------------------------------------------------
# Axes and grids
# --------------------------------------------------------------------------------------


def test_periodic_full_turn_leaves_out_the_endpoint() -> None:
    step = math.pi / 180
    ax = axis_range("q1", -math.pi, math.pi, step, periodic=True)
    assert len(ax.values) == 360
    assert ax.values[0] == -math.pi
    assert ax.values[-1] == pytest.approx(math.pi - step, abs=1e-12)
    assert ax.periodic and ax.step == step and not ax.fixed
    np.testing.assert_allclose(np.diff(ax.values), step, rtol=1e-9)


def test_non_periodic_range_includes_the_stop() -> None:
    ax = axis_range("x", 0.0, 1.0, 0.01, periodic=False)
    assert len(ax.values) == 101
    assert ax.values[0] == 0.0 and ax.values[-1] == pytest.approx(1.0, abs=1e-12)
    assert not ax.periodic
    # A stop off the grid is not reached; a partial turn does not wrap.
    assert axis_range("x", 0.0, 1.0, 0.3, False).values == pytest.approx((0.0, 0.3, 0.6, 0.9))
    partial = axis_range("q", -1.0, 1.0, 0.5, periodic=True)
    assert len(partial.values) == 5 and not partial.periodic


@pytest.mark.parametrize(
    ("start", "stop", "step", "match"),
    [
        (0.0, 1.0, 0.0, "step must be positive"),
        (0.0, 1.0, -0.1, "step must be positive"),
        (0.0, 1.0, math.nan, "step is not finite"),
        (0.0, 1.0, math.inf, "step is not finite"),
        (math.nan, 1.0, 0.1, "start is not finite"),
        (0.0, -math.inf, 0.1, "stop is not finite"),
        (1.0, 0.0, 0.1, "below start"),
        (0.0, 1.0, 1e-12, "too many"),
    ],
)
def test_axis_range_bad_input(start, stop, step, match) -> None:
    with pytest.raises(InputError, match=f"axis q.*{match}"):
        axis_range("q", start, stop, step, periodic=False)


def test_make_grid_errors_name_the_coordinate() -> None:
    r = (0.0, 1.0, 0.5)
    with pytest.raises(InputError, match="unknown coordinate 'q3'"):
        make_grid(PLANAR, {"q1": r, "q2": r, "q3": r})
    with pytest.raises(InputError, match="unknown coordinate 'theta'"):
        make_grid(PLANAR, {"q1": r, "q2": r}, periodic={"theta": True})
    with pytest.raises(InputError, match=r"\['q2'\] need a range"):
        make_grid(PLANAR, {"q1": r})
    with pytest.raises(InputError, match=r"\['q1'\] given both"):
        make_grid(PLANAR, {"q1": r, "q2": r}, fixed={"q1": 0.0})
    with pytest.raises(InputError, match="q2: fixed value is not finite"):
        make_grid(PLANAR, {"q1": r}, fixed={"q2": math.nan})


def test_huge_grid_is_refused_before_allocating(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_points(self: Grid) -> np.ndarray:
        raise AssertionError("the grid's poses were built")

    monkeypatch.setattr(Grid, "points", no_points)
    t0 = time.perf_counter()
    # 1001^3 * 101^3 poses: every axis is fine on its own, the product is not.
    ranges = {c: (0.0, 1.0, 0.001) for c in "xyz"} | {c: (-1.0, 1.0, 0.02) for c in "abc"}
    with pytest.raises(InputError, match="exceeds the limit"):
        make_grid(SPATIAL, ranges)
    assert time.perf_counter() - t0 < 2.0
    # Just under the limit is accepted (and still not allocated): 1000^3 * 2 poses.
    ok = {c: (0.0, 0.999, 0.001) for c in "xyz"} | {"a": (0.0, 1.0, 1.0)}
    grid = make_grid(SPATIAL, ok, fixed={"b": 0.0, "c": 0.0})
    assert grid.size == 2 * 1000**3 <= MAX_POSES


def test_fixed_coordinates_are_not_dims() -> None:
    grid = make_grid(
        SPATIAL, {"x": (0, 1, 0.5), "z": (0, 1, 0.25)}, fixed=dict(y=0.5, a=0, b=0, c=0)
    )
    assert grid.dims == ("x", "z") and grid.shape == (3, 5) and grid.size == 15
    q = grid.points()
    assert q.shape == (3, 5, 6)
    np.testing.assert_array_equal(q[2, 1], [1.0, 0.5, 0.25, 0.0, 0.0, 0.0])
    # Periodicity can be switched off per coordinate: a whole turn then keeps its stop.
    turn = {"q1": (-math.pi, math.pi, math.pi / 2), "q2": (0, 1, 0.5)}
    wrapped = make_grid(PLANAR, turn)
    opened = make_grid(PLANAR, turn, periodic={"q1": False})
    assert wrapped.axes[0].periodic and len(wrapped.axes[0].values) == 4
    assert not opened.axes[0].periodic and len(opened.axes[0].values) == 5


# --------------------------------------------------------------------------------------
# Connected components across periodic seams
# --------------------------------------------------------------------------------------


def flood_fill(mask: np.ndarray, periodic) -> tuple[np.ndarray, int]:
    """Breadth-first search over face neighbours, modular indexing on periodic axes."""
    labels = np.zeros(mask.shape, dtype=int)
    n = 0
    for start in zip(*np.nonzero(mask), strict=True):
        if labels[start]:
            continue
        n += 1
        labels[start] = n
        queue = collections.deque([start])
        while queue:
            cell = queue.popleft()
            for ax, step in itertools.product(range(mask.ndim), (-1, 1)):
                nb = list(cell)
                nb[ax] += step
                if periodic[ax]:
                    nb[ax] %= mask.shape[ax]
                elif not 0 <= nb[ax] < mask.shape[ax]:
                    continue
                nb = tuple(nb)
                if mask[nb] and not labels[nb]:
                    labels[nb] = n
                    queue.append(nb)
    return labels, n


def assert_same_partition(got: np.ndarray, want: np.ndarray) -> None:
    """The same regions, whatever their numbering: a bijection between labels."""
    assert np.array_equal(got == 0, want == 0)
    pairs = set(zip(got[want > 0].tolist(), want[want > 0].tolist(), strict=True))
    assert len(pairs) == len({a for a, _ in pairs}) == len({b for _, b in pairs})


def test_band_across_the_seam_is_one_region() -> None:
    mask = np.zeros((12, 8), dtype=bool)
    mask[:2, 2:5] = True  # just above -180 deg ...
    mask[-2:, 3:6] = True  # ... and just below +180 deg, touching across the seam
    assert label_components(mask, [True, False])[1] == 1
    assert label_components(mask, [False, False])[1] == 2
    # Wrapping the other axis does not join them.
    assert label_components(mask, [False, True])[1] == 2
    da = xr.DataArray(mask, dims=("q1", "q2"))
    da["q1"] = ("q1", np.arange(12), {"periodic": 1})
    da["q2"] = ("q2", np.arange(8), {"periodic": 0})
    assert components(da) == 1


def test_diagonal_band_on_a_torus() -> None:
    """Cells with i - j in {0, 1} (mod 10): a closed staircase around the torus; without
    wrapping the corner cell (0, 9) is cut off from the rest."""
    i, j = np.indices((10, 10))
    mask = ((i - j) % 10) <= 1
    for periodic, count in (((True, True), 1), ((False, False), 2)):
        labels, n = label_components(mask, periodic)
        want, m = flood_fill(mask, periodic)
        assert n == m == count
        assert_same_partition(labels, want)


@pytest.mark.parametrize("seed", range(12))
def test_random_masks_match_flood_fill(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(1, 9, size=2 if seed % 2 else 3))
    mask = rng.random(shape) < rng.uniform(0.3, 0.7)
    periodic = [bool(p) for p in rng.random(len(shape)) < 0.5]
    labels, n = label_components(mask, periodic)
    want, m = flood_fill(mask, periodic)
    assert n == m
    assert labels.max() == n
    assert_same_partition(labels, want)


def test_published_region_counts() -> None:
    ds = planar_grid()
    # Published: the SW is one connected region, the WCW two disconnected regions
    # (Section 5.2, Fig. 6; docs/reproduction.md), both joints wrapping.
    assert components(ds.sw) == 1
    assert components(ds.wcw) == 2
    assert flood_fill(ds.wcw.values, (True, True))[1] == 2
    # Without the wrap the count would differ: the seams matter on this grid.
    assert label_components(ds.wcw.values, (False, False))[1] != 2


# --------------------------------------------------------------------------------------
# The Dataset and its files
# --------------------------------------------------------------------------------------

VARIABLES = ("seacm", "kappa", "sw", "pcw", "wcw", "valid", "mcs")


def test_dataset_labels() -> None:
    ds = coarse_planar_grid()
    step = math.radians(30)
    assert ds.seacm.dims == ("q1", "q2") and ds.sizes == {"q1": 12, "q2": 12}
    for dim in ("q1", "q2"):
        np.testing.assert_allclose(ds[dim].values, -math.pi + step * np.arange(12), atol=1e-12)
        assert ds[dim].attrs == {"units": "rad", "periodic": 1, "step": step}
    assert set(ds.data_vars) == set(VARIABLES)
    for name in VARIABLES:
        assert ds[name].attrs["long_name"], name
        assert ds[name].attrs["units"], name
    assert ds.seacm.attrs["units"] == "rad/s^2" and ds.mcs.attrs["units"] == "rad/s"
    assert ds.attrs["robot"] == "paper-planar"
    assert list(ds.attrs["f_min"]) == [0.0] * 4 and list(ds.attrs["f_max"]) == [250.0] * 4
    assert list(ds.attrs["gravity"]) == [0.0, 0.0, -9.81]
    assert ds.attrs["cablecap_version"] == cablecap.__version__
    for name in ("sw", "pcw", "wcw", "valid"):
        assert ds[name].dtype == bool, name


def test_dataset_values_follow_the_grid() -> None:
    """Each cell holds the metrics of its own pose, and the conditions follow eq. (17-18)."""
    ds = coarse_planar_grid()
    q = np.stack(np.meshgrid(ds.q1.values, ds.q2.values, indexing="ij"), axis=-1)
    want = metrics.evaluate(PLANAR, q, ("seacm", "kappa", "wcw"))
    np.testing.assert_array_equal(ds.seacm.values, want["seacm"])
    np.testing.assert_array_equal(ds.kappa.values, want["kappa"])
    np.testing.assert_array_equal(ds.wcw.values, want["wcw"] == 1.0)
    np.testing.assert_array_equal(ds.sw.values, ds.seacm.values >= 0)
    np.testing.assert_array_equal(ds.pcw.values, ds.seacm.values > 0)
    # One pose, called on its own: the coordinate order is the robot's.
    i, j = 4, 9
    alone = metrics.seacm(PLANAR, [ds.q1.values[i], ds.q2.values[j]])
    assert float(ds.seacm[i, j]) == pytest.approx(float(alone), rel=1e-12)
    assert volume_fraction(ds.sw) == pytest.approx(ds.sw.values.mean())


def _write_and_read(ds: xr.Dataset, path, kind: str) -> xr.Dataset:
    if kind == "netcdf":
        ds.to_netcdf(path)
        with xr.open_dataset(path) as f:
            return f.load()
    ds.to_zarr(path, mode="w", consolidated=False)
    return xr.open_zarr(path, consolidated=False).load()


@pytest.mark.parametrize("kind", ["netcdf", "zarr"])
def test_round_trip_keeps_values_dtypes_and_labels(tmp_path, kind: str) -> None:
    ds = coarse_planar_grid()
    back = _write_and_read(ds, tmp_path / f"ws.{'nc' if kind == 'netcdf' else 'zarr'}", kind)
    for name in VARIABLES:
        # Booleans come back as booleans (xarray encodes them with a dtype attribute).
        assert back[name].dtype == ds[name].dtype, name
        xr.testing.assert_identical(back[name], ds[name])
    for key in ("robot", "f_min", "f_max", "gravity", "cablecap_version"):
        np.testing.assert_array_equal(back.attrs[key], ds.attrs[key], err_msg=key)
    for dim in ("q1", "q2"):
        assert back[dim].attrs == ds[dim].attrs


@pytest.mark.parametrize("kind", ["netcdf", "zarr"])
def test_round_trip_is_identical(tmp_path, kind: str) -> None:
    ds = coarse_planar_grid()
    back = _write_and_read(ds, tmp_path / f"ws.{'nc' if kind == 'netcdf' else 'zarr'}", kind)
    xr.testing.assert_identical(back, ds)


def test_spatial_grid_at_fixed_rotation_flags_zero_length_cables() -> None:
    """At z = 0.95 and zero rotation cables 1-4 reach their base points at (x, y) =
    (0.15, 0.1), (0.85, 0.1), (0.85, 0.9), (0.15, 0.9): the platform points are offset by
    (-+0.15, -+0.1, +0.05) from the body origin, the base points sit at z = 1."""
    grid = make_grid(
        SPATIAL,
        {"x": (0.15, 0.85, 0.7), "y": (0.1, 0.9, 0.8), "z": (0.5, 0.95, 0.45)},
        fixed={"a": 0.0, "b": 0.0, "c": 0.0},
    )
    ds = evaluate_grid(SPATIAL, grid, ("seacm", "kappa", "sw", "wcw"))
    assert ds.seacm.dims == ("x", "y", "z") and ds.seacm.shape == (2, 2, 2)
    for c in "abc":
        assert ds[c].shape == () and float(ds[c]) == 0.0
    for c, unit in zip("xyza", ("m", "m", "m", "rad"), strict=True):
        assert ds[c].attrs["units"] == unit
    top = np.zeros((2, 2, 2), dtype=bool)
    top[:, :, 1] = True
    np.testing.assert_array_equal(ds.valid.values, ~top)
    assert np.all(np.isnan(ds.seacm.values[top])) and np.all(np.isfinite(ds.seacm.values[~top]))
    assert not ds.sw.values[top].any() and not ds.wcw.values[top].any()
    # Every metric is NaN where the pose is not valid, finite elsewhere.
    np.testing.assert_array_equal(np.isnan(ds.kappa.values), top)
    # sw counts only valid poses, and volume fractions count the invalid ones as outside.
    np.testing.assert_array_equal(ds.sw.values[~top], ds.seacm.values[~top] >= 0)
    assert volume_fraction(ds.sw) == ds.sw.values[~top].sum() / 8
    pose = [float(ds.x[1]), float(ds.y[0]), float(ds.z[0]), 0.0, 0.0, 0.0]
    alone = metrics.seacm(SPATIAL, pose)
    assert float(ds.seacm[1, 0, 0]) == pytest.approx(float(alone), rel=1e-12)


def test_unknown_grid_metric_is_refused() -> None:
    grid = make_grid(PLANAR, {"q1": (0, 1, 0.5), "q2": (0, 1, 0.5)})
    with pytest.raises(InputError, match="unknown metric.*'volume'"):
        evaluate_grid(PLANAR, grid, ("seacm", "volume"))
