"""Wrench-feasible and dynamic workspace conditions (workspace.evaluate_grid)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

import cablecap
from cablecap import InputError

ROBOT = cablecap.robots.paper_planar()
GRID = cablecap.make_grid(
    ROBOT, {"q1": (-np.pi, np.pi, np.pi / 9), "q2": (-np.pi, np.pi, np.pi / 9)}
)
BOX = np.array([[a, b] for a in (-4.0, 4.0) for b in (-3.0, 3.0)])


def test_box_vertices() -> None:
    got = cablecap.box([4.0, 3.0])
    assert sorted(map(tuple, got)) == sorted(map(tuple, BOX))
    np.testing.assert_allclose(cablecap.box([1.0], center=[2.0]).ravel(), [1.0, 3.0])
    with pytest.raises(InputError, match="box"):
        cablecap.box([-1.0, 2.0])


@pytest.fixture(scope="module")
def ds():
    return cablecap.evaluate_grid(
        ROBOT,
        GRID,
        ("seacm", "kappa", "sw", "wfw", "dw"),
        desired_wrenches=BOX,
        desired_accelerations=None,
        desired_speed=1.5,
    )


def _feasible_by_lp(q: np.ndarray, wrench: np.ndarray) -> bool:
    """Independent check of eq. (4) at rest: is there f in [f_min, f_max] with
    -L^T f = G + w?"""
    d = cablecap.dynamics(ROBOT, q)
    res = linprog(
        np.zeros(ROBOT.n_cables),
        A_eq=-d.L.T,
        b_eq=d.G + wrench,
        bounds=list(zip(ROBOT.f_min, ROBOT.f_max, strict=True)),
        method="highs",
    )
    return res.status == 0


def test_wfw_matches_linear_programs(ds) -> None:
    q = GRID.points().reshape(-1, 2)
    wfw = ds.wfw.values.reshape(-1)
    margin = ds.wfw_margin.values.reshape(-1)
    for k in range(q.shape[0]):
        if abs(margin[k]) < 1e-6:  # on the boundary the LP's tolerance decides
            continue
        expected = all(_feasible_by_lp(q[k], w) for w in BOX)
        assert wfw[k] == expected, (np.rad2deg(q[k]), margin[k])


def test_wfw_with_zero_wrench_is_the_static_workspace() -> None:
    # W_d = {0}: eq. (4) becomes G in W_a, the static workspace (eq. 18) computed in the
    # acceleration space; the two computations share no kernel beyond the facets.
    ds0 = cablecap.evaluate_grid(ROBOT, GRID, ("sw", "wfw"), desired_wrenches=np.zeros((1, 2)))
    assert np.array_equal(ds0.wfw.values, ds0.sw.values)


def test_wfw_shrinks_with_the_desired_set(ds) -> None:
    big = cablecap.evaluate_grid(ROBOT, GRID, ("wfw",), desired_wrenches=2 * BOX)
    assert np.all(big.wfw_margin.values <= ds.wfw_margin.values + 1e-9)
    assert big.wfw.sum() < ds.wfw.sum()


def test_dw_margin_is_the_eq12_bound(ds) -> None:
    # A_d = {0}: the bound of eq. (12) at speed v is SEACM - kappa v^2.
    expected = ds.seacm.values - ds.kappa.values * 1.5**2
    np.testing.assert_allclose(ds.dw_margin.values, expected, rtol=1e-12, atol=1e-9)
    assert np.array_equal(ds.dw.values, expected >= 0)


def test_dw_with_accelerations_is_an_acm_bound() -> None:
    accel = np.array([[5.0, 5.0], [-5.0, 5.0], [0.0, -7.0]])
    q = GRID.points()
    got = cablecap.dynamic_margin(ROBOT, q, accel, speed=0.0)
    per_vertex = np.stack([cablecap.acm(ROBOT, q, np.zeros_like(q), v) for v in accel])
    np.testing.assert_allclose(got, per_vertex.min(axis=0), rtol=1e-12, atol=1e-9)


def test_condition_inputs_are_checked() -> None:
    with pytest.raises(InputError, match="desired_wrenches"):
        cablecap.evaluate_grid(ROBOT, GRID, ("wfw",))
    with pytest.raises(InputError, match="speed"):
        cablecap.dynamic_margin(ROBOT, GRID.points(), None, speed=-1.0)
    with pytest.raises(InputError, match="desired_wrenches"):
        cablecap.wrench_feasibility(ROBOT, GRID.points(), np.zeros((2, 3)))


def test_cli_wrench_and_acceleration_boxes(tmp_path) -> None:
    import xarray as xr
    from typer.testing import CliRunner

    from cablecap.cli import app

    out = tmp_path / "w.nc"
    args = ["workspace", "paper-planar", "--axis", "q1=-180:180:20", "--axis", "q2=-180:180:20",
            "--deg", "--metrics", "wfw,dw", "--wrench-box", "4,3", "--speed", "1.5",
            "--out", str(out), "--quiet"]  # fmt: skip
    run = CliRunner().invoke(app, args)
    assert run.exit_code == 0, run.output
    got = xr.open_dataset(out)
    grid = cablecap.make_grid(
        ROBOT, {"q1": (-np.pi, np.pi, np.pi / 9), "q2": (-np.pi, np.pi, np.pi / 9)}
    )
    ref = cablecap.evaluate_grid(
        ROBOT, grid, ("wfw", "dw"), desired_wrenches=BOX, desired_speed=1.5
    )
    np.testing.assert_allclose(got.wfw_margin.values, ref.wfw_margin.values, rtol=1e-12)
    np.testing.assert_allclose(got.dw_margin.values, ref.dw_margin.values, rtol=1e-12)
    bad = CliRunner().invoke(app, [*args[:-3], "--wrench-box", "1", "--out", str(out)])
    assert bad.exit_code == 2


def test_zarr_store_takes_wfw_and_dw_as_netcdf_does(tmp_path) -> None:
    """``.zarr`` and ``.nc`` outputs hold the same wfw and dw; the desired sets key the
    store, so a resumed run with another speed is refused instead of mixing results."""
    import xarray as xr
    from typer.testing import CliRunner

    from cablecap.cli import app

    args = ["workspace", "paper-planar", "--axis", "q1=-180:180:20", "--axis", "q2=-180:180:20",
            "--deg", "--metrics", "seacm,wfw,dw", "--wrench-box", "4,3", "--accel-box", "1,2",
            "--speed", "1.5", "--quiet"]  # fmt: skip
    for name in ("w.nc", "w.zarr"):
        run = CliRunner().invoke(app, [*args, "--out", str(tmp_path / name)])
        assert run.exit_code == 0, run.output
    nc = xr.open_dataset(tmp_path / "w.nc")
    zarr = xr.open_zarr(tmp_path / "w.zarr", consolidated=False)
    for name in ("wfw", "wfw_margin", "dw", "dw_margin", "seacm", "valid"):
        np.testing.assert_array_equal(zarr[name].values, nc[name].values, err_msg=name)
    assert zarr.wfw.dtype == bool and 0 < zarr.wfw.values.mean() < 1
    assert 0 < zarr.dw.values.mean() < 1
    again = CliRunner().invoke(app, [*args[:-3], "--speed", "1", "--quiet",
                                     "--out", str(tmp_path / "w.zarr")])  # fmt: skip
    assert again.exit_code == 2
    assert "desired sets" in again.stderr
