"""Several threads at once (issue 14): with jaxlib 0.10.0-0.11.0, batched LAPACK calls made
from several Python threads deadlocked, and dask's threaded scheduler (the default of
``cablecap workspace ... --out x.zarr``) hung on the 6-DoF robot ``paper-spatial``.

Each test fails on a timeout instead of hanging: worker threads are daemons joined with a
deadline, subprocesses run with a timeout, and pytest-timeout bounds the whole test.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cablecap

SPATIAL = cablecap.robots.paper_spatial()
METRICS = ("seacm", "wcw", "kappa")


def _box_poses(n: int) -> np.ndarray:
    """n^3 positions in [0.2, 0.8]^3 at zero rotation, shape (n^3, 6)."""
    v = np.linspace(0.2, 0.8, n)
    xyz = np.stack(np.meshgrid(v, v, v, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.concatenate([xyz, np.zeros_like(xyz)], axis=1)


def _in_threads[T](jobs: list[Callable[[], T]], timeout: float) -> list[T]:
    """Run each job in its own daemon thread, all released at once; their results in
    order. Fails (instead of hanging) if any is not done within ``timeout`` seconds; a
    job's exception is raised here."""
    start = threading.Barrier(len(jobs))
    results: dict[int, T] = {}
    errors: list[BaseException] = []

    def run(i: int) -> None:
        try:
            start.wait()
            results[i] = jobs[i]()
        except BaseException as err:  # noqa: BLE001 - re-raised in the main thread
            errors.append(err)

    threads = [threading.Thread(target=run, args=(i,), daemon=True) for i in range(len(jobs))]
    for t in threads:
        t.start()
    deadline = time.monotonic() + timeout
    for t in threads:
        t.join(max(0.0, deadline - time.monotonic()))
    stuck = [t.name for t in threads if t.is_alive()]
    assert not stuck, f"threads {stuck} still running after {timeout} s: deadlocked?"
    if errors:
        raise errors[0]
    return [results[i] for i in range(len(jobs))]


@pytest.mark.timeout(600)
def test_threads_give_the_single_threaded_results() -> None:
    """Three threads on three slices of 21^3 spatial poses (3087 each: every thread runs a
    full 2048-pose chunk and a padded one), twice over, in opposite orders (SEACM alone,
    then SEACM + WCW + kappa, whose kappa is a second compiled program, and the other way
    round): the same bits as one single-threaded call. The compiled batch size is the same
    (2048) either way, and a pose's result does not depend on its place in the batch."""
    q = _box_poses(21)
    parts = np.array_split(q, 3)
    assert all(len(p) > 2048 for p in parts)

    Out = tuple[list[np.ndarray], list[dict[str, np.ndarray]]]

    def job(part: np.ndarray, seacm_first: bool) -> Callable[[], Out]:
        def run() -> Out:
            alone: list[np.ndarray] = []
            several: list[dict[str, np.ndarray]] = []
            for _ in range(2):
                for what in ("seacm", "all") if seacm_first else ("all", "seacm"):
                    if what == "seacm":
                        alone.append(cablecap.seacm(SPATIAL, part))
                    else:
                        several.append(cablecap.evaluate(SPATIAL, part, METRICS))
            return alone, several

        return run

    got = _in_threads([job(p, i % 2 == 0) for i, p in enumerate(parts)], timeout=400)
    ref_seacm = cablecap.seacm(SPATIAL, q)
    ref = cablecap.evaluate(SPATIAL, q, METRICS)
    assert np.isfinite(ref_seacm).all() and (ref_seacm > 0).any() and (ref_seacm < 0).any()
    np.testing.assert_array_equal(ref["seacm"], ref_seacm)
    for rnd in range(2):
        alone = np.concatenate([g[0][rnd] for g in got])
        np.testing.assert_array_equal(alone, ref_seacm)
        for name in METRICS:
            several = np.concatenate([g[1][rnd][name] for g in got])
            np.testing.assert_array_equal(several, ref[name], err_msg=name)


@pytest.mark.timeout(600)
def test_readme_spatial_zarr_command_on_threads(tmp_path: Path) -> None:
    """The README's spatial ``.zarr`` command at 0.02 m (51^3 poses, 51 blocks) on dask's
    threaded scheduler (the default) finishes, and the store holds what one
    single-threaded evaluate_grid of the same grid gives, bit for bit."""
    out = tmp_path / "s.zarr"
    axes = {"x": (0.0, 1.0, 0.02), "y": (0.0, 1.0, 0.02), "z": (0.0, 1.0, 0.02)}
    cmd = [sys.executable, "-m", "cablecap", "workspace", "paper-spatial"]
    for name in axes:
        cmd += ["--axis", f"{name}=0:1:0.02"]
    for name in "abc":
        cmd += ["--fix", f"{name}=0"]
    cmd += ["--metrics", "seacm,wcw,kappa,mcs", "--out", str(out)]
    t0 = time.monotonic()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=480, cwd=tmp_path)
    took = time.monotonic() - t0
    assert res.returncode == 0, res.stderr[-4000:]
    assert f"wrote {out}" in res.stderr, res.stderr[-4000:]

    ds = xr.open_zarr(out, consolidated=False).load()
    names = {"seacm", "wcw", "kappa", "mcs", "valid"}
    assert set(ds.data_vars) == names
    for name in names:
        assert ds[name].dims == ("x", "y", "z") and ds[name].shape == (51, 51, 51), name
    for name in "abc":
        assert ds[name].shape == () and float(ds[name]) == 0.0
    assert ds.attrs["robot"] == "paper-spatial"
    # Sensible values: SEACM finite at every pose (no cable reaches its base point on this
    # grid), positive inside, negative near the floor; the WCW a proper part of the cube.
    seacm, wcw, mcs = ds.seacm.values, ds.wcw.values, ds.mcs.values
    assert ds.valid.values.all() and np.isfinite(seacm).all()
    assert seacm[25, 25, 25] > 0 and (seacm < 0).any()
    assert 0 < wcw.mean() < 1 and np.isfinite(ds.kappa.values).all()
    assert (mcs >= 0).all() and mcs.max() > 0 and not (mcs[seacm < 0] > 0).any()

    # A few poses against cablecap.seacm directly (another batch size: rounding may differ).
    picks = [(25, 25, 25), (10, 40, 20), (45, 5, 30), (3, 30, 47)]
    q = np.array([[float(ds.x[i]), float(ds.y[j]), float(ds.z[k]), 0, 0, 0] for i, j, k in picks])
    direct = cablecap.evaluate(SPATIAL, q, METRICS)
    stored = {n: np.array([ds[n].values[p] for p in picks]) for n in METRICS}
    np.testing.assert_allclose(stored["seacm"], direct["seacm"], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(stored["kappa"], direct["kappa"], rtol=1e-10)
    np.testing.assert_array_equal(stored["wcw"], direct["wcw"] == 1.0)

    # The whole grid, single-threaded in this process: the same store, bit for bit.
    grid = cablecap.make_grid(SPATIAL, axes, fixed={"a": 0.0, "b": 0.0, "c": 0.0})
    ref = cablecap.evaluate_grid(SPATIAL, grid, ("seacm", "wcw", "kappa", "mcs"))
    assert set(ref.data_vars) == names
    for name in names:
        x, y = ds[name].values, ref[name].values
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    for name in ("x", "y", "z"):
        np.testing.assert_array_equal(ds[name].values, ref[name].values)
    print(f"README spatial .zarr command, 51^3 poses: {took:.1f} s")


@pytest.mark.timeout(600)
def test_chunks_in_flight_equal_one_at_a_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """cablecap's own chunk workers (two chunks in flight from the main thread) give the
    bits of one chunk at a time, in float64 and on the device the caller chose, though JAX's
    float64 switch and default device are thread-local."""
    import jax

    import cablecap._batch as _batch

    q = _box_poses(14)  # 2744 poses: two chunks of 2048
    parallel = cablecap.evaluate(SPATIAL, q, METRICS)
    dyn = cablecap.dynamics(SPATIAL, q)
    with jax.default_device(jax.devices("cpu")[0]):
        on_cpu = cablecap.evaluate(SPATIAL, q, METRICS)
    monkeypatch.setattr(_batch, "WORKERS", 1)
    serial = cablecap.evaluate(SPATIAL, q, METRICS)
    for name in METRICS:
        np.testing.assert_array_equal(parallel[name], serial[name])
        np.testing.assert_array_equal(on_cpu[name], serial[name])
    assert dyn.M.dtype == np.float64
    np.testing.assert_array_equal(dyn.M, cablecap.dynamics(SPATIAL, q).M)
