"""Maximum controllable speed (Algorithm 1, cablecap.controllable_speed) against a brute-force loop.

The brute force follows docs/reproduction.md's reading of Algorithm 1 literally: for every
cell and every i = 1..cap it collects the neighbourhood of radius r_i = i * step by
comparing index distances to every other cell (wrapped on periodic axes, the grid's edge
clipping the others), takes rho_min = min(max(SEACM, 0)) and kappa_max = max(kappa) over
it, evaluates eq. (24) V_i = sqrt(2 rho_min r_i / (1 + 2 kappa_max r_i)) and keeps the
largest V_i. No filters, no early stop.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import pytest
import xarray as xr

from cablecap import InputError
from cablecap.controllable_speed import mcs, mcs_dataset
from cablecap.robots import paper_planar
from cablecap.workspace import evaluate_grid, make_grid

CAP = 25


def index_distances(shape: tuple[int, ...], periodic: tuple[bool, ...]) -> np.ndarray:
    """|index difference| per axis between every pair of cells, shape (cells, cells, axes):
    the short way round on a periodic axis."""
    cells = np.array(list(itertools.product(*[range(n) for n in shape])))
    diff = np.abs(cells[:, None, :] - cells[None, :, :])
    n = np.asarray(shape)
    return np.where(np.asarray(periodic), np.minimum(diff, n - diff), diff)


def brute_force_mcs(seacm, kappa, step, periodic, shape, cap=CAP) -> np.ndarray:
    rho = np.where(np.isnan(seacm), 0.0, np.maximum(seacm, 0.0)).reshape(-1)
    kap = np.where(np.isnan(kappa), np.inf, kappa).reshape(-1)
    dist = index_distances(seacm.shape, tuple(periodic))
    box = dist.max(axis=-1)
    ball2 = np.sum(dist**2, axis=-1)
    best = np.zeros(rho.size)
    for cell in range(rho.size):  # every cell, every radius: no filters, no early stop
        for i in range(1, cap + 1):
            inside = box[cell] <= i if shape == "box" else ball2[cell] <= i * i
            rho_min = rho[inside].min()
            kappa_max = kap[inside].max()
            r = i * step
            # eq. (24); an infinite kappa (NaN input) allows no speed.
            v = (
                0.0
                if math.isinf(kappa_max)
                else math.sqrt(2 * rho_min * r / (1 + 2 * kappa_max * r))
            )
            best[cell] = max(best[cell], v)
    return best.reshape(seacm.shape)


SHAPES = ["box", "ball"]

CASES = {
    "2d-torus": ((9, 11), (True, True)),
    "2d-open": ((9, 11), (False, False)),
    "2d-mixed": ((9, 11), (True, False)),
    "3d-mixed": ((5, 6, 4), (False, True, True)),
    "3d-open": ((4, 5, 3), (False, False, False)),
}


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("low", [-1.0, 0.5], ids=["some-negative", "all-positive"])
def test_mcs_equals_brute_force(case: str, shape: str, low: float) -> None:
    """With SEACM partly negative most neighbourhoods soon contain a zero and V stops early;
    all positive, V keeps growing with r until the cap, so the cap is reached."""
    grid_shape, periodic = CASES[case]
    seed = [list(CASES).index(case), ["box", "ball"].index(shape), int(low > 0)]
    rng = np.random.default_rng(seed)
    seacm = rng.uniform(low, 5.0, size=grid_shape)
    kappa = rng.uniform(0.1, 2.0, size=grid_shape)
    step = float(rng.uniform(0.01, 0.5))
    got = mcs(seacm, kappa, step, periodic, shape=shape, max_steps=CAP)
    want = brute_force_mcs(seacm, kappa, step, periodic, shape)
    assert got.shape == grid_shape
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if low > 0:
        assert np.all(want > 0)
    else:  # cells of negative SEACM have no capability at all
        assert np.all(want[seacm <= 0] == 0) and np.any(want > 0)


def test_ball_of_radius_one_contains_the_pose_and_its_face_neighbours() -> None:
    """One pose without capability in a capable grid: its own MCS, and that of its four
    face neighbours (distance 1 <= r_1), is 0 for the ball as for the box."""
    seacm = np.full((7, 7), 4.0)
    seacm[3, 3] = -1.0
    kappa = np.full((7, 7), 0.5)
    for shape in ("box", "ball"):
        got = mcs(seacm, kappa, 0.1, (False, False), shape=shape, max_steps=10)
        for i, j in ((3, 3), (2, 3), (4, 3), (3, 2), (3, 4)):
            assert got[i, j] == 0.0, (shape, i, j)


def test_cap_is_reached_when_capability_keeps_growing() -> None:
    """Constant SEACM a and kappa k everywhere: V_i = sqrt(2 a r_i / (1 + 2 k r_i)) grows
    with i, so the result is V at i = max_steps exactly."""
    a, k, step = 3.0, 0.5, 0.1
    for cap in (1, 7, 40):
        got = mcs(np.full((6, 5), a), np.full((6, 5), k), step, (True, False), max_steps=cap)
        r = cap * step
        np.testing.assert_allclose(got, math.sqrt(2 * a * r / (1 + 2 * k * r)), rtol=1e-14)


def test_without_coriolis_speed_grows_like_sqrt_2_a_r() -> None:
    """kappa = 0: eq. (24) is sqrt(2 rho r), the speed from which a constant deceleration
    rho stops within r."""
    got = mcs(np.full((4, 4), 2.0), np.zeros((4, 4)), 0.25, (False, False), max_steps=8)
    np.testing.assert_allclose(got, math.sqrt(2 * 2.0 * 8 * 0.25), rtol=1e-14)


def test_nan_seacm_is_no_capability_and_nan_kappa_is_infinite() -> None:
    rng = np.random.default_rng(5)
    seacm = rng.uniform(0.5, 5.0, size=(9, 11))
    kappa = rng.uniform(0.1, 2.0, size=(9, 11))
    periodic = (True, False)
    seacm_nan, kappa_nan = seacm.copy(), kappa.copy()
    seacm_nan[2, 3] = np.nan
    kappa_nan[6, 8] = np.nan
    got = mcs(seacm_nan, kappa_nan, 0.1, periodic, shape="box", max_steps=CAP)
    zeroed, infinite = seacm.copy(), kappa.copy()
    zeroed[2, 3] = 0.0
    infinite[6, 8] = np.inf
    want = brute_force_mcs(zeroed, infinite, 0.1, periodic, "box")
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # Every box around the NaN-kappa cell and its face neighbours contains it from i = 1.
    for i, j in ((6, 8), (5, 8), (7, 8), (6, 7), (6, 9)):
        assert got[i, j] == 0.0
    assert got[2, 3] == 0.0  # its own neighbourhood always holds a zero SEACM
    assert np.all(np.isfinite(got))
    # And the NaN cells lower their neighbours compared with the clean grid.
    clean = mcs(seacm, kappa, 0.1, periodic, shape="box", max_steps=CAP)
    assert np.all(got <= clean)
    assert got[2, 4] < clean[2, 4]


def test_bad_input_raises_input_error() -> None:
    a = np.ones((3, 4))
    with pytest.raises(InputError, match="differ in shape"):
        mcs(a, np.ones((4, 3)), 0.1, (False, False))
    with pytest.raises(InputError, match="periodic flags"):
        mcs(a, a, 0.1, (False,))
    for step in (0.0, -0.1, math.inf, math.nan):
        with pytest.raises(InputError, match="step"):
            mcs(a, a, step, (False, False))
    with pytest.raises(InputError, match="shape"):
        mcs(a, a, 0.1, (False, False), shape="diamond")  # type: ignore[arg-type]


@functools.cache
def coarse_planar_grid() -> xr.Dataset:
    """The planar robot on a 30-degree periodic grid (12 x 12 poses), the grid of the CLI
    tests too, so the compiled kernels are shared. Cached; callers must not modify it."""
    robot = paper_planar()
    step = math.radians(30)
    grid = make_grid(robot, {"q1": (-math.pi, math.pi, step), "q2": (-math.pi, math.pi, step)})
    names = ("seacm", "kappa", "sw", "pcw", "wcw", "mcs")
    # 144 poses run padded to 256 whatever the default chunk (other modules shrink it).
    return evaluate_grid(robot, grid, names, chunk=256)


@pytest.mark.parametrize("shape", ["box", "ball"])
def test_mcs_dataset_labels_and_values(shape: str) -> None:
    ds = coarse_planar_grid()
    step = math.radians(30)
    da = mcs_dataset(ds, shape)
    assert isinstance(da, xr.DataArray)
    assert da.name == ("mcs" if shape == "box" else "mcs_ball")
    assert da.dims == ds.seacm.dims == ("q1", "q2")
    for dim in da.dims:
        np.testing.assert_array_equal(da[dim].values, ds[dim].values)
        assert da[dim].attrs == ds[dim].attrs
    assert da.attrs["neighbourhood"] == shape
    assert da.attrs["units"] == "rad/s"
    assert "Algorithm 1" in da.attrs["long_name"]
    seacm, kappa = ds.seacm.values, ds.kappa.values
    np.testing.assert_array_equal(da.values, mcs(seacm, kappa, step, (True, True), shape=shape))
    if shape == "box":  # evaluate_grid's own "mcs" variable is this one
        xr.testing.assert_identical(ds.mcs, da)


@pytest.mark.parametrize("shape", SHAPES)
def test_mcs_on_planar_torus_equals_brute_force(shape: str) -> None:
    """Real SEACM and kappa, both axes wrapping: small enough for the brute force."""
    ds = coarse_planar_grid()
    seacm, kappa, step = ds.seacm.values, ds.kappa.values, math.radians(30)
    got = mcs(seacm, kappa, step, (True, True), shape=shape, max_steps=CAP)
    want = brute_force_mcs(seacm, kappa, step, (True, True), shape, cap=CAP)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_mcs_dataset_needs_seacm_kappa_and_a_step() -> None:
    ds = coarse_planar_grid()
    with pytest.raises(InputError, match="kappa"):
        mcs_dataset(ds[["seacm"]])
    bare = ds[["seacm", "kappa"]].copy(deep=True)
    for dim in ("q1", "q2"):
        bare[dim].attrs = {}
    with pytest.raises(InputError, match="step"):
        mcs_dataset(bare)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_ball_rings_are_the_cells_between_consecutive_radii(k: int) -> None:
    """The ball iteration adds ring i = {o : (i-1)^2 < |o|^2 <= i^2} at step i: checked
    against filtering the whole cube [-i, i]^k, each offset once."""
    from cablecap.controllable_speed import _ring

    for i in range(1, 24 if k < 3 else 12):
        got = sorted(map(tuple, _ring(i, k).tolist()))
        cube = itertools.product(range(-i, i + 1), repeat=k)
        want = sorted(o for o in cube if (i - 1) ** 2 < sum(x * x for x in o) <= i * i)
        assert got == want, (k, i)
