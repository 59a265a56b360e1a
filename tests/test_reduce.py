"""Grids reduced over axes as they stream (``evaluate_grid(..., reduce=)``, ``run_grid``,
``cablecap workspace --reduce``).

The oracle is the unreduced grid, evaluated whole and folded afterwards by xarray's own
min / max / all / any: the reduced run must equal it bit for bit (min and max are exact, and
both runs compile the same batch size). The spatial case is issue 12's acceptance test on a
7^3 position grid (the 21^3 one runs in ``benchmarks/bench_reduce.py``); the planar robot
serves the store, the CLI and the errors, on grids small enough to stay cheap.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import cablecap
from cablecap import InputError, robots, store, workspace
from cablecap.cli import app

SPATIAL = robots.paper_spatial()
PLANAR = robots.paper_planar()
ROTATION = ("a", "b", "c")
#: Three metrics of one compiled kernel (the facets part only; kappa would compile another).
SPATIAL_METRICS = ("seacm", "sw", "wcw")
PLANAR_METRICS = ("seacm", "sw", "wcw")


def _spatial_grid() -> cablecap.Grid:
    """7^3 positions by 0.1 m x +-10 deg (5 values) on a, b, c: 42,875 poses. At (x, y, z) =
    (0.15, 0.1, 0.95) and zero rotation the platform corner (-0.15, -0.1, 0.05) meets base
    point (0, 0, 1): cable 1 has zero length there, the only pose that is not valid."""
    ten = math.radians(10)
    return cablecap.make_grid(
        SPATIAL,
        {
            "x": (0.15, 0.75, 0.1),
            "y": (0.1, 0.7, 0.1),
            "z": (0.35, 0.95, 0.1),
            **{c: (-ten, ten, ten / 2) for c in ROTATION},
        },
    )


def _planar_grid(step_deg: float = 10.0) -> cablecap.Grid:
    s = math.radians(step_deg)
    return cablecap.make_grid(PLANAR, {"q1": (-math.pi, math.pi, s), "q2": (-math.pi, math.pi, s)})


def _folded(full: xr.Dataset, dims: tuple[str, ...], op: str) -> dict[str, np.ndarray]:
    """The unreduced Dataset folded by xarray: min propagates NaN (``skipna=False``), max
    skips it; conditions (and ``valid``) by all / any."""
    out = {}
    for name, v in full.data_vars.items():
        if v.dtype == bool:
            out[name] = (v.all(dims) if op == "min" else v.any(dims)).values
        elif op == "min":
            out[name] = v.min(dims, skipna=False).values
        else:
            out[name] = v.max(dims, skipna=True).values
    return out


def _assert_bits(ds: xr.Dataset, expected: dict[str, np.ndarray]) -> None:
    assert set(ds.data_vars) == set(expected)
    for name, want in expected.items():
        got = ds[name].values
        assert got.dtype == want.dtype and got.shape == want.shape, name
        assert got.tobytes() == want.tobytes(), name  # bit for bit, NaN and signed zeros too


@pytest.fixture(scope="module")
def spatial_full() -> xr.Dataset:
    return cablecap.evaluate_grid(SPATIAL, _spatial_grid(), SPATIAL_METRICS)


@pytest.mark.parametrize("op", ["min", "max"])
def test_orientation_workspace_is_the_fold_of_the_full_grid(
    spatial_full: xr.Dataset, op: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 12's acceptance (on 7^3 positions): the total-orientation workspace (min) and
    the best-orientation map (max) equal the fold of the unreduced 6-D grid, bit for bit,
    also when the poses stream in 21 slices of one 2,048-pose batch (the last one partial,
    slices ending inside a position's rotations)."""
    grid = _spatial_grid()
    expected = _folded(spatial_full, ROTATION, op)
    ds = cablecap.evaluate_grid(SPATIAL, grid, SPATIAL_METRICS, reduce=dict.fromkeys(ROTATION, op))
    _assert_bits(ds, expected)
    assert ds.seacm.dims == ("x", "y", "z") and set(ds.coords) == {"x", "y", "z"}
    monkeypatch.setattr(workspace, "SLICE_POSES", 1)
    _assert_bits(
        cablecap.evaluate_grid(SPATIAL, grid, SPATIAL_METRICS, reduce=dict.fromkeys(ROTATION, op)),
        expected,
    )
    # The attributes record the reduction; every variable says how it was folded (CF).
    assert ds.attrs["reduce_op"] == op and ds.attrs["reduce_axes"] == "a b c"
    assert ds.attrs["reduce_units"] == "rad rad rad"
    for c in ROTATION:
        assert ds.attrs[f"reduce_{c}"] == list(spatial_full[c].values)
    word = {"min": "minimum", "max": "maximum"}[op]
    assert all(v.attrs["cell_methods"] == f"a: b: c: {word}" for v in ds.data_vars.values())
    assert ds.seacm.attrs["units"] == spatial_full.seacm.attrs["units"]


def test_nan_and_conditions_under_min_and_max(spatial_full: xr.Dataset) -> None:
    """The one pose that cannot be evaluated (zero-length cable at zero rotation) makes its
    position NaN and not valid under min, and is skipped under max; a float metric is NaN
    exactly where ``valid`` is False, and ``sw`` is the SEACM fold's sign (eq. 18)."""
    assert int((~spatial_full.valid).sum()) == 1
    worst = cablecap.evaluate_grid(
        SPATIAL, _spatial_grid(), SPATIAL_METRICS, reduce={"a": "min", "b": "min", "c": "min"}
    )
    best = cablecap.evaluate_grid(
        SPATIAL, _spatial_grid(), SPATIAL_METRICS, reduce={"a": "max", "b": "max", "c": "max"}
    )
    corner = {"x": 0, "y": 0, "z": -1}
    assert not bool(worst.valid[corner]) and math.isnan(float(worst.seacm[corner]))
    assert bool(best.valid[corner]) and math.isfinite(float(best.seacm[corner]))
    for ds in (worst, best):
        np.testing.assert_array_equal(np.isnan(ds.seacm.values), ~ds.valid.values)
        np.testing.assert_array_equal(ds.sw.values, np.nan_to_num(ds.seacm.values, nan=-1) >= 0)
    # The total-orientation workspace lies inside the best-orientation one, not equal to it.
    assert np.all(best.sw.values >= worst.sw.values) and (best.sw > worst.sw).any()


def test_slices_do_not_grow_with_the_reduced_samples(monkeypatch: pytest.MonkeyPatch) -> None:
    """Memory-flat: the poses evaluated at once are bounded by SLICE_POSES (rounded to whole
    compiled batches), whatever the number of samples of the reduced axes."""
    seen: list[int] = []
    evaluate = workspace.evaluate

    def spy(robot: cablecap.Robot, q: np.ndarray, *args: object, **kwargs: object) -> object:
        seen.append(int(np.prod(q.shape[:-1])))
        return evaluate(robot, q, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(workspace, "evaluate", spy)
    monkeypatch.setattr(workspace, "SLICE_POSES", 4096)
    for samples in (144, 288, 576):  # of q2, by 2.5, 1.25 and 0.625 deg
        seen.clear()
        s = 2 * math.pi / samples
        grid = cablecap.make_grid(
            PLANAR, {"q1": (-math.pi, math.pi, math.pi / 18), "q2": (-math.pi, math.pi, s)}
        )
        ds = cablecap.evaluate_grid(PLANAR, grid, PLANAR_METRICS, reduce={"q2": "min"})
        assert ds.seacm.shape == (36,) and sum(seen) == 36 * samples
        assert max(seen) == 4096


def test_store_blocks_over_the_kept_axes_and_resume(tmp_path: Path) -> None:
    """A .zarr run reducing the leading axis: blocks over q2 only, the same bits and
    attributes as evaluate_grid; a run resumed after losing blocks ends the same; other
    reductions into the store are refused."""
    grid = _planar_grid(10.0)
    ref = cablecap.evaluate_grid(PLANAR, grid, PLANAR_METRICS, reduce={"q1": "max"})
    path = tmp_path / "r.zarr"
    seen: list[tuple[int, int]] = []
    ds = store.run_grid(
        PLANAR,
        grid,
        PLANAR_METRICS,
        path,
        chunk_poses=8,
        reduce={"q1": "max"},
        progress=lambda d, t: seen.append((d, t)),
    ).load()
    assert seen[-1] == (5, 5)  # 36 kept cells in blocks of 8
    _assert_bits(ds, {k: v.values for k, v in ref.data_vars.items()})
    settings = json.loads(ds.attrs.pop(store.SETTINGS_ATTR))
    assert settings["reduce"] == {"axes": ["q1"], "op": "max"}
    assert ds.attrs == ref.attrs and list(ds.coords) == ["q2"]
    for name in ds.data_vars:
        assert ds[name].attrs == ref[name].attrs, name
    done = path / ".cablecap" / "done"
    for marker in ("1", "3", "complete"):
        (done / marker).unlink()
    again = store.run_grid(PLANAR, grid, PLANAR_METRICS, path, chunk_poses=8, reduce={"q1": "max"})
    _assert_bits(again.load(), {k: v.values for k, v in ref.data_vars.items()})
    for other in ({"q1": "min"}, {"q2": "max"}, None):
        with pytest.raises(InputError, match="reduction"):
            store.run_grid(PLANAR, grid, PLANAR_METRICS, path, chunk_poses=8, reduce=other)


def test_every_axis_reduced_gives_scalars(tmp_path: Path) -> None:
    """Regression: with no kept axis the result is 0-d (one kept cell), in memory and in a
    store, and equals the max over the whole unreduced grid."""
    grid = _planar_grid(10.0)
    full = cablecap.evaluate_grid(PLANAR, grid, PLANAR_METRICS)
    both = {"q1": "max", "q2": "max"}
    ds = cablecap.evaluate_grid(PLANAR, grid, PLANAR_METRICS, reduce=both)
    _assert_bits(ds, _folded(full, ("q1", "q2"), "max"))
    assert ds.seacm.shape == () and ds.attrs["reduce_axes"] == "q1 q2"
    stored = store.run_grid(PLANAR, grid, PLANAR_METRICS, tmp_path / "s.zarr", reduce=both)
    _assert_bits(stored.load(), {k: v.values for k, v in ds.data_vars.items()})


def test_cli_reduce_writes_the_reduced_netcdf(tmp_path: Path) -> None:
    out = tmp_path / "best.nc"
    axes = ["--axis", "q1=-180:180:10", "--axis", "q2=-180:180:10", "--deg"]
    args = ["workspace", "paper-planar", *axes, "--metrics", ",".join(PLANAR_METRICS)]
    result = CliRunner().invoke(app, [*args, "--reduce", "q2=min", "--quiet", "--out", str(out)])
    assert result.exit_code == 0, result.output
    ref = cablecap.evaluate_grid(PLANAR, _planar_grid(10.0), PLANAR_METRICS, reduce={"q2": "min"})
    with xr.open_dataset(out) as ds:
        _assert_bits(ds, {k: v.values for k, v in ref.data_vars.items()})
        assert ds.attrs["reduce_op"] == "min" and ds.attrs["reduce_axes"] == "q2"
        assert len(ds.attrs["reduce_q2"]) == 36


@pytest.mark.parametrize(
    ("reduce", "metrics", "culprit"),
    [
        ({"a": "min", "b": "max"}, ("seacm",), "one op for every axis"),
        ({"a": "mean"}, ("seacm",), "'mean'"),
        ({"q": "min"}, ("seacm",), "unknown axis 'q'"),
        ({"x": "min"}, ("seacm",), "axis 'x' is fixed"),
        ({}, ("seacm",), "no axes"),
        ({"a": "min"}, ("seacm", "kappa", "mcs"), "grid metric(s) ['mcs']"),
    ],
)
def test_bad_reductions_are_refused(
    reduce: dict[str, str], metrics: tuple[str, ...], culprit: str
) -> None:
    grid = cablecap.make_grid(
        SPATIAL,
        {"a": (0.0, 0.1, 0.1), "y": (0.2, 0.3, 0.1)},
        {"x": 0.5, "z": 0.5, "b": 0.0, "c": 0.0},
    )
    with pytest.raises(InputError) as err:
        cablecap.evaluate_grid(SPATIAL, grid, metrics, reduce=reduce)
    assert culprit in str(err.value)


def test_cli_reduce_usage_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Bad --reduce specs exit 2 with one line; without --metrics the default drops MCS."""
    runner = CliRunner()
    base = ["workspace", "paper-planar", "--axis", "q1=0:10:10", "--axis", "q2=0:10:10", "--deg"]
    out = ["--quiet", "--out", str(tmp_path / "x.nc")]
    for spec, culprit in (("q2", "expected AXES=OP"), ("=min", "expected AXES=OP")):
        result = runner.invoke(app, [*base, "--reduce", spec, *out])
        assert result.exit_code == 2 and culprit in result.stderr, result.output
    result = runner.invoke(app, [*base, "--reduce", "q1=min", "--reduce", "q1,q2=min", *out])
    assert result.exit_code == 2 and "reduced twice" in result.stderr, result.output
    result = runner.invoke(app, [*base, "--metrics", "seacm,mcs", "--reduce", "q1=min", *out])
    assert result.exit_code == 2 and "['mcs']" in result.stderr, result.output
    # What the command asks evaluate_grid for (stopped there: kappa would compile a kernel).
    asked: list[tuple[list[str], object]] = []

    def stop(robot: object, grid: object, names: list[str], **kwargs: object) -> None:
        asked.append((names, kwargs["reduce"]))
        raise InputError("stopped")

    monkeypatch.setattr(workspace, "evaluate_grid", stop)
    for extra in (["--reduce", "q1,q2=max"], []):
        result = runner.invoke(app, [*base, *extra, *out])
        assert result.exit_code == 2 and "stopped" in result.stderr, result.output
    assert asked == [
        (["seacm", "kappa", "sw", "pcw", "wcw"], {"q1": "max", "q2": "max"}),
        (["seacm", "kappa", "sw", "pcw", "wcw", "mcs"], None),
    ]
