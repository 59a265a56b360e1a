"""Clearance along a path: :func:`cablecap.interference.along_path` against the
clearance at the samples and a dense resampling, and ``trajectory`` refusing a path that
runs a cable through a pillar (``--allow-interference`` to go on)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import cablecap
from cablecap import Box, InputError, clearance
from cablecap.cli import app
from cablecap.interference import along_path
from test_interference import crossing_robot


def line(a: np.ndarray, b: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s (n,), q (n, d) and q' (n, d) of the straight path a -> b, s in [0, 1]."""
    s = np.linspace(0.0, 1.0, n)
    return s, a + s[:, None] * (b - a), np.broadcast_to(b - a, (n, a.size))


def test_samples_and_the_estimate_between_them() -> None:
    """Two 1 mm cables brought past each other (they cross at y = 0): the samples' values
    are cablecap.clearance's, the first interfering sample is found, and the estimate
    between samples finds the crossing a dense resampling finds."""
    robot = crossing_robot(diameter=0.001)
    a, b = np.array([0.5, -0.2, 0.5]), np.array([0.5, 0.2, 0.5])
    s, q, dq = line(a, b, 12)  # no sample at y = 0
    got = along_path(robot, s, q, dq)
    np.testing.assert_array_equal(got.clearance, clearance(robot, q))
    assert got.first_interference() is None  # every sample misses the crossing
    dense = clearance(robot, line(a, b, 4001)[1])
    assert dense.min() == pytest.approx(-0.001, abs=1e-9)
    step = got.between.argmin()
    # The estimate finds the crossing's step; it is at least the true least clearance
    # there (here the rate is steepest at the samples) and at most the samples' least.
    assert got.between[step] <= got.clearance[step : step + 2].min()
    assert got.between[step] == pytest.approx(-0.001, abs=2e-4)
    assert got.between_worst[step] == 0
    s, q, dq = line(a, b, 11)  # y = 0 is a sample
    where, pair, value = along_path(robot, s, q, dq).first_interference()
    assert where == pytest.approx(0.5) and value == pytest.approx(-0.001, abs=1e-12)
    assert str(pair) == "cable 'a' segment 0 / cable 'b' segment 0"


def pillar_robot() -> cablecap.Robot:
    base = cablecap.robots.paper_spatial()
    return dataclasses.replace(base, obstacles=(Box((0.72, 0.3, 0.4), (0.12, 0.12, 0.8)),))


def test_trajectory_refuses_an_interfering_path(tmp_path: Path) -> None:
    robot = pillar_robot()
    start, end = [0.3, 0.3, 0.5, 0, 0, 0], [0.55, 0.45, 0.5, 0, 0, 0]
    assert clearance(robot, end) < 0 < clearance(robot, start)
    with pytest.raises(InputError, match=r"interferes at s = .*obstacle 0.*--allow-interference"):
        cablecap.trajectory(robot, [start, end], n=21)
    ds = cablecap.trajectory(robot, [start, end], n=21, allow_interference=True)
    np.testing.assert_array_equal(ds.clearance.values, clearance(robot, ds.q.values))
    assert ds.attrs["min_clearance_m"] == pytest.approx(float(ds.clearance.min()))
    model = tmp_path / "pillar.toml"
    cablecap.save(robot, model)
    args = ["trajectory", str(model), "--waypoints", "0.3,0.3,0.5,0,0,0;0.55,0.45,0.5,0,0,0"]
    args += ["--n", "21", "--out", str(tmp_path / "t.nc"), "--quiet"]
    refused = CliRunner().invoke(app, args)
    assert refused.exit_code == 2 and "interferes at s =" in refused.output
    done = CliRunner().invoke(app, [*args, "--allow-interference"])
    assert done.exit_code == 0, done.output
    with xr.open_dataset(tmp_path / "t.nc") as out:
        assert float(out.clearance.min()) < 0
