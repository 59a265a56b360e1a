"""Resumable, chunked, parallel grids in a Zarr store (cablecap.store)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cablecap
from cablecap import robots, store

#: The console script installed beside this interpreter.
CABLECAP = str(Path(sys.executable).with_name("cablecap"))
METRICS = ("seacm", "kappa", "sw", "pcw", "wcw", "mcs")


def _planar_grid(step_deg: float) -> tuple[cablecap.Robot, cablecap.Grid]:
    robot = robots.BUILTIN["paper-planar"]()
    s = np.deg2rad(step_deg)
    return robot, cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, s), "q2": (-np.pi, np.pi, s)})


def _assert_same(a: xr.Dataset, b: xr.Dataset, attrs: bool = True) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        x, y = a[name].values, b[name].values
        assert x.dtype == y.dtype, name
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
    for name in a.coords:
        assert np.array_equal(a[name].values, b[name].values), name
    if attrs:
        assert a.attrs == b.attrs


#: The resumable runs killed and resumed: the planar robot's 0.5 deg grid (72 blocks of
#: 7200 poses), and the spatial one's README command (on dask's threads, the 6-DoF robot
#: of issue 14) on 11^3 poses in 33 blocks of 4 x 11 poses or fewer (a block's poses are
#: padded to one 2048-pose batch: more blocks would cost time, not coverage).
KILLED_RUNS = {
    "planar": (
        "paper-planar",
        ["--deg", "--axis", "q1=-180:180:0.5", "--axis", "q2=-180:180:0.5"],
        ["--chunk-poses", "7200"],
        len(range(0, 720, 10)),  # 7200 poses per block = 10 rows of 720
    ),
    "spatial": (
        "paper-spatial",
        [*(f"--axis={c}=0:1:0.1" for c in "xyz"), *(f"--fix={c}=0" for c in "abc")],
        ["--metrics", "seacm,wcw,kappa,mcs", "--chunk-poses", "44"],
        11 * len(range(0, 11, 4)),  # 44 poses per block = 4 z columns of 11
    ),
}


def _cli(out: Path, robot: str, *extra: str) -> list[str]:
    return [CABLECAP, "workspace", robot, "--out", str(out), "--quiet", *extra]


@pytest.mark.timeout(600)
@pytest.mark.parametrize("which", list(KILLED_RUNS))
def test_sigkill_and_resume_is_bit_identical(tmp_path: Path, which: str) -> None:
    robot, grid, options, total = KILLED_RUNS[which]
    killed, clean = tmp_path / "killed.zarr", tmp_path / "clean.zarr"
    done = killed / ".cablecap" / "done"
    args = (*grid, *options)
    proc = subprocess.Popen(
        _cli(killed, robot, *args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 120
    n_done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        n_done = len(list(done.glob("[0-9]*"))) if done.is_dir() else 0
        if n_done >= 3:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_done = len(list(done.glob("[0-9]*")))
    assert 1 <= n_done < total
    assert not store.is_complete(killed)
    subprocess.run(_cli(killed, robot, *args), check=True, timeout=240)
    subprocess.run(_cli(clean, robot, *args), check=True, timeout=240)
    assert store.is_complete(killed) and len(list(done.glob("[0-9]*"))) == total
    a = xr.open_zarr(killed, consolidated=False, decode_coords=False).load()
    b = xr.open_zarr(clean, consolidated=False, decode_coords=False).load()
    _assert_same(a, b)
    assert "mcs" in a and a.attrs["robot"] == robot


def test_chunk_sizes_and_cluster_match_serial(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    robot, grid = _planar_grid(5.0)
    ref = cablecap.evaluate_grid(robot, grid, METRICS)
    seen: list[tuple[int, int]] = []
    for i, cp in enumerate((None, 100, 1000)):
        ds = store.run_grid(
            robot,
            grid,
            METRICS,
            tmp_path / f"s{i}.zarr",
            chunk_poses=cp,
            progress=lambda d, t: seen.append((d, t)),
        )
        _assert_same(ref, ds.load(), attrs=False)
        assert {k: ds.attrs[k] for k in ref.attrs} == ref.attrs
    assert seen[-1][0] == seen[-1][1] and seen[0][0] == 0
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster,
        Client(cluster) as client,
    ):
        ds = store.run_grid(
            robot, grid, METRICS, tmp_path / "c.zarr", chunk_poses=500, scheduler=client
        )
        _assert_same(ref, ds.load(), attrs=False)
        ds = store.run_grid(
            robot,
            grid,
            METRICS,
            tmp_path / "d.zarr",
            chunk_poses=500,
            scheduler=cluster.scheduler_address,
        )
        _assert_same(ref, ds.load(), attrs=False)


def test_other_settings_are_refused(tmp_path: Path) -> None:
    robot, grid = _planar_grid(10.0)
    path = tmp_path / "s.zarr"
    store.run_grid(robot, grid, ("seacm", "kappa"), path)
    again = store.run_grid(robot, grid, ("seacm", "kappa"), path)  # same settings: fine
    assert store.is_complete(path) and "seacm" in again
    _, other_grid = _planar_grid(20.0)
    cases = [
        (robot, grid, ("seacm",), "metrics"),
        (robot.with_force_bounds(0.0, 200.0), grid, ("seacm", "kappa"), "robot"),
        (robot, other_grid, ("seacm", "kappa"), "grid"),
    ]
    for r, g, m, what in cases:
        with pytest.raises(cablecap.InputError, match=what):
            store.run_grid(r, g, m, path)
    with pytest.raises(cablecap.InputError, match="block layout"):
        store.run_grid(robot, grid, ("seacm", "kappa"), path, chunk_poses=36)
    (tmp_path / "plain.zarr").mkdir()
    with pytest.raises(cablecap.InputError, match="not a cablecap store"):
        store.run_grid(robot, grid, ("seacm",), tmp_path / "plain.zarr")
    cmd = [
        CABLECAP,
        "workspace",
        "paper-planar",
        "--out",
        str(path),
        "--deg",
        "--axis",
        "q1=-180:180:10",
        "--axis",
        "q2=-180:180:10",
        "--metrics",
        "seacm,kappa",
        "--f-max",
        "200",
        "--quiet",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1
    assert "other settings" in res.stderr and "robot" in res.stderr
