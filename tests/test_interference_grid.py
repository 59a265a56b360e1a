"""Clearance and the interference-free workspace as grid metrics: evaluate_grid, the Zarr
store, reductions and ``cablecap workspace --metrics ifw,clearance``, each against
:func:`cablecap.clearance` itself on a robot whose two cables cross at y = 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import strict_json
from cablecap import clearance, evaluate_grid, make_grid, save
from cablecap.cli import app
from cablecap.store import run_grid
from test_interference import crossing_robot


def _grid():
    robot = crossing_robot()
    ranges = {"x": (0.4, 0.6, 0.1), "y": (-0.2, 0.2, 0.05), "z": (0.5, 0.5, 0.1)}
    return robot, make_grid(robot, ranges)


def test_grid_metrics_are_the_clearance_and_its_sign() -> None:
    robot, grid = _grid()
    ds = evaluate_grid(robot, grid, ("clearance", "ifw"))
    least = clearance(robot, grid.points())
    np.testing.assert_array_equal(ds.clearance.values, least)
    np.testing.assert_array_equal(ds.ifw.values, least >= 0)
    assert ds.clearance.attrs["units"] == "m" and ds.ifw.dtype == bool
    # The cables cross in the plane y = 0 only.
    assert not ds.ifw.sel(y=0.0, method="nearest").any()
    assert ds.ifw.sel(y=0.2, method="nearest").all()


def test_store_and_reduction_agree_with_the_whole_grid(tmp_path: Path) -> None:
    robot, grid = _grid()
    whole = evaluate_grid(robot, grid, ("clearance", "ifw"))
    stored = run_grid(robot, grid, ("clearance", "ifw"), tmp_path / "c.zarr", chunk_poses=5)
    for name in ("clearance", "ifw"):
        np.testing.assert_array_equal(stored[name].values, whole[name].values)
    folded = evaluate_grid(robot, grid, ("clearance", "ifw"), reduce={"x": "min"})
    np.testing.assert_array_equal(folded.clearance.values, whole.clearance.min("x").values)
    np.testing.assert_array_equal(folded.ifw.values, whole.ifw.all("x").values)


def _workspace(model: Path, out: Path, metrics: str, *extra: str) -> None:
    """``cablecap workspace`` on :func:`_grid`'s grid of the model file."""
    result = CliRunner().invoke(
        app,
        ["workspace", str(model), "--axis", "x=0.4:0.6:0.1", "--axis", "y=-0.2:0.2:0.05"]
        + ["--fix", "z=0.5", "--metrics", metrics, "--out", str(out), "--quiet", *extra],
    )
    assert result.exit_code == 0, result.output


def test_workspace_command(tmp_path: Path) -> None:
    model, out = tmp_path / "crossing.toml", tmp_path / "ifw.nc"
    robot, grid = _grid()
    save(robot, model)
    _workspace(model, out, "sw,ifw,clearance")
    with xr.open_dataset(out) as ds:
        np.testing.assert_allclose(
            ds.clearance.values.reshape(-1), clearance(robot, grid.points()).reshape(-1)
        )
        assert ds.ifw.dtype == bool


def test_cable_diameter_override(tmp_path: Path) -> None:
    """--cable-diameter D: the clearance of the crossing cables (10 mm each in the file)
    becomes that of cables of diameter D, by the library's own with_cable_diameters: two
    1 mm cables have 9 mm more room between them (half of each diameter, twice)."""
    model, out = tmp_path / "crossing.toml", tmp_path / "thin.nc"
    robot, grid = _grid()
    save(robot, model)
    _workspace(model, out, "clearance", "--cable-diameter", "0.001")
    thin = robot.with_cable_diameters(0.001)
    assert [c.diameter for c in thin.cables] == [0.001, 0.001]
    with xr.open_dataset(out) as ds:
        got = ds.clearance.values.reshape(-1)
    np.testing.assert_allclose(got, clearance(thin, grid.points()).reshape(-1), rtol=1e-14)
    before = clearance(robot, grid.points()).reshape(-1)
    np.testing.assert_allclose(got - before, 0.01 - 0.001, atol=1e-14)


def test_evaluate_and_pose_take_the_clearance_metrics(tmp_path: Path) -> None:
    """cablecap.evaluate (the pose-level entry) and ``cablecap pose --metrics`` give the
    clearance of cablecap.clearance and ifw as a condition (1.0 / 0.0)."""
    from cablecap import evaluate

    robot, grid = _grid()
    q = grid.points().reshape(-1, robot.dof)
    got = evaluate(robot, q, ("clearance", "ifw", "sw"))
    least = clearance(robot, q)
    np.testing.assert_array_equal(got["clearance"], least)
    np.testing.assert_array_equal(got["ifw"], (least >= 0).astype(float))
    assert set(got) == {"clearance", "ifw", "sw"} and 0.0 in got["ifw"]
    crossing, model = q[np.argmin(least)], tmp_path / "crossing.toml"
    save(robot, model)
    result = CliRunner().invoke(
        app,
        ["pose", str(model), "--q", ",".join(map(repr, crossing.tolist()))]
        + ["--metrics", "ifw,clearance", "--json"],
    )
    assert result.exit_code == 0, result.output
    out = strict_json.loads(result.stdout)
    assert out["ifw"] is False and out["clearance"] == pytest.approx(float(least.min()), abs=1e-12)
