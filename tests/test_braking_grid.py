"""The certified braking MCS as a grid metric: evaluate_grid, the Zarr store, reductions
and ``cablecap workspace --metrics braking_mcs``, each against braking_speed itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from cablecap import braking_speed, evaluate_grid, make_grid
from cablecap.cli import app
from cablecap.robots import paper_planar, paper_spatial
from cablecap.store import run_grid

runner = CliRunner()

#: A coarse planar grid (deg): 6 x 5 poses, inside and outside the static workspace.
PLANAR_AXES = {"q1": (-150.0, 150.0, 60.0), "q2": (-120.0, 120.0, 60.0)}


def _planar_grid():
    robot = paper_planar()
    axes = {k: tuple(np.deg2rad(v)) for k, v in PLANAR_AXES.items()}
    return robot, make_grid(robot, axes)


def test_grid_metric_is_the_least_braking_speed_and_its_direction() -> None:
    robot, grid = _planar_grid()
    ds = evaluate_grid(robot, grid, ("braking_mcs", "sw"), braking_directions=8)
    got = braking_speed(robot, grid.points(), 8)
    np.testing.assert_array_equal(ds.braking_mcs.values, got.speed.min(axis=-1))
    index = ds.braking_mcs_direction.values
    picked = np.take_along_axis(got.speed, index[..., None], axis=-1)[..., 0]
    np.testing.assert_array_equal(picked, ds.braking_mcs.values)
    table = np.asarray(ds.braking_mcs_direction.attrs["directions"]).reshape(-1, robot.dof)
    np.testing.assert_array_equal(table, got.directions)
    assert ds.braking_mcs.attrs["units"] == "rad/s"
    # Outside the static workspace nothing can hold the robot, so it cannot stop there.
    assert np.all(ds.braking_mcs.values[~ds.sw.values] == 0.0)
    assert np.any(ds.braking_mcs.values > 0.0)


def test_store_and_reduction_agree_with_the_whole_grid(tmp_path: Path) -> None:
    robot, grid = _planar_grid()
    whole = evaluate_grid(robot, grid, ("braking_mcs",), braking_directions=8)
    stored = run_grid(
        robot, grid, ("braking_mcs",), tmp_path / "b.zarr", chunk_poses=7, braking_directions=8
    )
    np.testing.assert_array_equal(stored.braking_mcs.values, whole.braking_mcs.values)
    np.testing.assert_array_equal(
        stored.braking_mcs_direction.values, whole.braking_mcs_direction.values
    )
    folded = evaluate_grid(
        robot, grid, ("braking_mcs",), braking_directions=8, reduce={"q2": "min"}
    )
    np.testing.assert_array_equal(folded.braking_mcs.values, whole.braking_mcs.min("q2").values)
    # The index of a minimum over other poses would point nowhere: not folded.
    assert "braking_mcs_direction" not in folded


def _workspace(*args: str):
    return runner.invoke(app, ["workspace", *args, "--quiet"])


@pytest.mark.timeout(600)
def test_workspace_command_on_the_planar_and_the_spatial_robot(tmp_path: Path) -> None:
    out = tmp_path / "p.nc"
    axes = [f"--axis={k}={a:g}:{b:g}:{s:g}" for k, (a, b, s) in PLANAR_AXES.items()]
    result = _workspace(
        "paper-planar", *axes, "--deg", "--metrics", "braking_mcs,mcs", "--directions", "8",
        "--out", str(out),
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    robot, grid = _planar_grid()
    with xr.open_dataset(out) as ds:
        expected = braking_speed(robot, grid.points(), 8).speed.min(axis=-1)
        np.testing.assert_allclose(ds.braking_mcs.values, expected, rtol=1e-12)
    spatial = tmp_path / "s.nc"
    result = _workspace(
        "paper-spatial", "--axis", "x=0.4:0.6:0.2", "--fix", "y=0.5",
        "--axis", "z=0.3:0.5:0.2", "--fix", "a=0", "--fix", "b=0", "--fix", "c=0",
        "--metrics", "braking_mcs", "--directions", "12", "--out", str(spatial),
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    with xr.open_dataset(spatial) as ds:
        q = np.array([[x, 0.5, z, 0.0, 0.0, 0.0] for x in (0.4, 0.6) for z in (0.3, 0.5)])
        expected = braking_speed(paper_spatial(), q, 12).speed.min(axis=-1)
        # The command's batches differ from this call's: rounding of a few ulp.
        np.testing.assert_allclose(ds.braking_mcs.values.reshape(-1), expected, rtol=1e-12)


def test_too_few_directions_is_one_line(tmp_path: Path) -> None:
    result = _workspace(
        "paper-planar", "--axis", "q1=0:1:1", "--axis", "q2=0:1:1", "--metrics", "braking_mcs",
        "--directions", "3", "--out", str(tmp_path / "x.nc"),
    )  # fmt: skip
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--directions" in lines[0] and "4" in lines[0], result.stderr
    assert not (tmp_path / "x.nc").exists()


def test_a_pose_with_a_zero_length_cable_is_flagged_not_fatal() -> None:
    """A point mass whose third cable has zero length at z = -1 m: that pose's braking MCS
    is NaN and flagged invalid; the others are computed (lines crossing it cannot pass)."""
    from test_cli import _point_mass

    robot = _point_mass()
    grid = make_grid(robot, {"x": (-0.5, 0.5, 0.5), "z": (-1.0, 0.0, 0.5)})
    ds = evaluate_grid(robot, grid, ("braking_mcs", "sw"), braking_directions=4)
    at = {"x": 0.0, "z": -1.0}
    assert np.isnan(float(ds.braking_mcs.sel(at))) and not bool(ds.valid.sel(at))
    others = ds.braking_mcs.values[ds.valid.values]
    assert others.size == grid.size - 1 and np.all(np.isfinite(others))
    assert np.any(others > 0)
