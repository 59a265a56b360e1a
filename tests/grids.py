"""Grids shared by several test modules, computed once per session (callers must not
modify them)."""

from __future__ import annotations

import functools
import math

import xarray as xr

from cablecap import _batch
from cablecap.robots import paper_planar
from cablecap.workspace import evaluate_grid, make_grid

#: The published grid's metrics (docs/reproduction.md: SW, WCW, SEACM and box MCS).
GRID_METRICS = ("seacm", "kappa", "sw", "pcw", "wcw", "mcs")

#: The library's own chunk size, read before any test shrinks it.
GRID_CHUNK = _batch.DEFAULT_CHUNK


@functools.cache
def planar_grid() -> xr.Dataset:
    """The planar robot over [-180, 180) deg x [-180, 180) deg at 1 deg, periodic: the grid
    of Section 5.2 (tests/test_metrics.py checks the paper's numbers on it, and
    tests/test_simulate.py validates the MCS by simulation on it)."""
    robot = paper_planar()
    step = math.pi / 180
    grid = make_grid(robot, {"q1": (-math.pi, math.pi, step), "q2": (-math.pi, math.pi, step)})
    # An explicit chunk: some modules shrink the default to share compiled kernels.
    return evaluate_grid(robot, grid, GRID_METRICS, chunk=GRID_CHUNK)
