"""The MCS block by block with a halo (cablecap.controllable_speed.mcs_region, and the store's MCS
step) against Algorithm 1 on the whole grid (cablecap.controllable_speed.mcs,
cablecap.evaluate_grid): equal bit for bit, V_max and the step that gave it."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

import cablecap
from cablecap import InputError, store
from cablecap.controllable_speed import mcs, mcs_region, mcs_steps
from test_store import _planar_grid

#: name: (grid shape, periodic flags, block shape, max_steps, lowest SEACM drawn).
CASES = {
    "1d-torus": ((41,), (True,), (6,), 1000, -0.3),
    "1d-open": ((41,), (False,), (6,), 1000, -0.3),
    "2d-torus": ((23, 17), (True, True), (5, 4), 1000, -0.3),
    "2d-open": ((23, 17), (False, False), (5, 4), 1000, -0.3),
    "2d-mixed": ((23, 17), (True, False), (4, 17), 1000, -0.3),
    "2d-capped": ((23, 17), (False, True), (5, 4), 12, 0.5),
    "3d-mixed": ((9, 11, 7), (True, False, True), (4, 3, 5), 1000, -0.05),
    "3d-open": ((9, 11, 7), (False, False, False), (2, 5, 7), 1000, -0.05),
}


def _fields(grid_shape: tuple[int, ...], low: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random SEACM from ``low`` (partly negative) to 5, two of them NaN, and kappa, partly
    zero (V then grows until a neighbour's kappa stops it), one of them NaN."""
    rng = np.random.default_rng(seed)
    seacm = rng.uniform(low, 5.0, size=grid_shape)
    seacm.flat[rng.integers(seacm.size, size=2)] = np.nan
    kappa = rng.uniform(0.05, 2.0, size=grid_shape)
    kappa[rng.random(grid_shape) < 0.15] = 0.0
    kappa.flat[rng.integers(kappa.size)] = np.nan
    return seacm, kappa


def _regions(grid_shape: tuple[int, ...], block: tuple[int, ...]):
    """The blocks of a grid, in C order; the last along an axis may be shorter."""
    counts = [range(-(-n // b)) for n, b in zip(grid_shape, block, strict=True)]
    for pos in itertools.product(*counts):
        yield tuple(
            slice(p * b, min(n, (p + 1) * b))
            for p, b, n in zip(pos, block, grid_shape, strict=True)
        )


def _tiled(seacm, kappa, step, periodic, shape, block, max_steps, depth):
    """mcs_region over every block of the grid, reading from the arrays; also, per block,
    the depth it needed and the cells of its last read."""
    best = np.full(seacm.shape, np.nan)
    best_i = np.full(seacm.shape, -1, dtype=np.int64)
    depths: list[int] = []
    reads: list[int] = []
    last = []

    def read(index):
        reads.append(int(np.prod([len(ix) for ix in index])))
        return seacm[np.ix_(*index)], kappa[np.ix_(*index)]

    for region in _regions(seacm.shape, block):
        v, i, d = mcs_region(
            read, seacm.shape, region, step, periodic, shape=shape, max_steps=max_steps, depth=depth
        )
        best[region], best_i[region] = v, i
        depths.append(d)
        last.append(reads[-1])
    return best, best_i, depths, last


@pytest.mark.parametrize("shape", ["box", "ball"])
@pytest.mark.parametrize("case", list(CASES))
def test_blocks_with_halo_equal_the_whole_grid(case: str, shape: str) -> None:
    grid_shape, periodic, block, max_steps, low = CASES[case]
    seacm, kappa = _fields(grid_shape, low, list(CASES).index(case))
    step = 0.07
    want, want_i = mcs_steps(seacm, kappa, step, periodic, shape=shape, max_steps=max_steps)
    got, got_i, depths, cells = _tiled(
        seacm, kappa, step, periodic, shape, block, max_steps, depth=1
    )
    assert np.array_equal(got, want) and np.array_equal(got_i, want_i)
    assert np.any(want > 0) and want_i.max() > 1
    # The doubling ran, and some blocks made do with less than the whole grid.
    assert max(depths) > 1
    assert min(cells) < seacm.size
    # Borders matter here: each block alone (its edges clipped) gives other values. Capped
    # at 10 steps: alone, a block of zero kappa would grow V until max_steps.
    alone = np.zeros_like(want)
    for region in _regions(grid_shape, block):
        flags = [per and b >= n for per, b, n in zip(periodic, block, grid_shape, strict=True)]
        alone[region] = mcs(
            seacm[region], kappa[region], step, flags, shape=shape, max_steps=min(max_steps, 10)
        )
    assert not np.array_equal(alone, want)


def test_a_converged_pose_stays_converged() -> None:
    """With kappa r ~ 1e16, V_i rounds to sqrt(rho / kappa) and V_2 exceeds V_1 by an ulp
    after the pose has converged at i = 1. The right half (kappa 0) keeps the whole-grid
    loop going for 40 steps while the left blocks stop early: only because a converged
    pose is frozen do the two agree."""
    seacm = np.r_[np.full(40, 2.4049690203765905), np.ones(40)]
    kappa = np.r_[np.full(40, 1.08308224753939e17), np.zeros(40)]
    want, want_i = mcs_steps(seacm, kappa, 0.07, (False,), shape="box")
    got, got_i, depths, _ = _tiled(seacm, kappa, 0.07, (False,), "box", (8,), 1000, 1)
    assert np.array_equal(got, want) and np.array_equal(got_i, want_i)
    assert np.all(want_i[:32] == 1) and max(depths) == 64


def test_a_wide_first_halo_is_kept_and_bad_input_raises() -> None:
    seacm, kappa = _fields((23, 17), -0.3, 0)
    want = mcs(seacm, kappa, 0.07, (True, False), shape="box")
    got, _, depths, _ = _tiled(seacm, kappa, 0.07, (True, False), "box", (5, 4), 1000, 8)
    assert np.array_equal(got, want) and min(depths) == 8

    def read(index):
        return seacm[np.ix_(*index)], kappa[np.ix_(*index)]

    region = (slice(0, 5), slice(0, 4))
    with pytest.raises(InputError, match="depth"):
        mcs_region(read, seacm.shape, region, 0.07, (True, False), depth=0)
    with pytest.raises(InputError, match="region"):
        mcs_region(read, seacm.shape, region[:1], 0.07, (True, False))
    with pytest.raises(InputError, match="periodic"):
        mcs_region(read, seacm.shape, region, 0.07, (True,))
    with pytest.raises(InputError, match="read gave"):
        mcs_region(lambda index: (seacm, kappa), seacm.shape, region, 0.07, (True, False))


@pytest.mark.parametrize(("tile_poses", "tiles"), [(1, (1, 5)), (24, (2, 12))])
def test_store_mcs_by_tiles_equals_evaluate_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tile_poses: int, tiles: tuple[int, int]
) -> None:
    """A 12 x 12 periodic grid in blocks of 1 x 5 poses (the last 1 x 2), its MCS in tiles
    of one block (halo on both axes) or of 2 x 12 poses (halo across rows only)."""
    monkeypatch.setattr(store, "MCS_TILE_POSES", tile_poses)
    robot, grid = _planar_grid(30.0)
    assert store._mcs_tiles(grid.shape, store.block_chunks(grid.shape, 5)) == tiles
    metrics = ("seacm", "kappa", "mcs", "mcs_ball")
    ref = cablecap.evaluate_grid(robot, grid, metrics)
    ds = store.run_grid(robot, grid, metrics, tmp_path / "s.zarr", chunk_poses=5).load()
    for name in ("mcs", "mcs_ball"):
        assert np.array_equal(ds[name].values, ref[name].values), name
        assert np.any(ref[name].values > 0)
        assert ds[name].attrs == ref[name].attrs
