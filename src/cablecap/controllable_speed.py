"""Maximum controllable speed (MCS) by Algorithm 1, as a neighbourhood filter on a grid.

For a pose q and radius r the MCS bound is eq. (24),

    V(q, r) = sqrt(2 varrho_min r / (1 + 2 kappa_max r)),

with varrho_min the smallest SEACM (clipped at 0) and kappa_max the largest kappa over the
neighbourhood B(q, r) (eq. 19). Algorithm 1 takes r_i = i * dq (dq the grid step) and
keeps the largest V_i over i (docs/reproduction.md gives this reading).

Neighbourhoods are counted in grid steps on every varying axis, so axes with different
units (m and rad) get i cells each; r_i uses the smallest step (a box of i cells on each
axis contains the ball of radius i * min step in every axis's own unit). Periodic axes
wrap, the others are clipped at the grid's edge. Two shapes:

- ``"box"`` (infinity norm): the setting that reproduces the paper's 7.69 rad/s; each step
  grows the box by one cell, a separable 3-wide min/max filter, so i steps cost O(i N).
- ``"ball"`` (Euclidean, eq. 19 as written): less conservative; step i gathers the
  O(i^(d-1)) cells the ball gains, around the poses not yet converged only.

Iteration stops when no pose can improve: V_i < sqrt(varrho_min / kappa_max), and that
bound only shrinks as i grows, so once it is below a pose's best V that pose is final (and
left alone from then on, which keeps it so in floating point too); the loop ends when every
pose is. ``max_steps`` caps the loop (robots without Coriolis terms keep growing).

Blocks. A pose's V_max thus depends only on its neighbourhoods up to the step at which it
converged. :func:`mcs_region` uses that to compute one block of a grid too large to filter
whole (see :mod:`cablecap.store`) from the block and a halo of D cells around it, doubling
D until every pose of the block converged within D steps: the same bits as :func:`mcs`
on the whole grid, in memory set by the block and its halo.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import xarray as xr
from scipy import ndimage

from . import registry
from ._errors import InputError

Shape = Literal["box", "ball"]


def box_extreme(
    a: np.ndarray, cells: int, periodic: Sequence[bool], *, op: str = "min"
) -> np.ndarray:
    """Min (or max) of ``a`` over the box of ``cells`` cells around every cell (periodic
    axes wrap, the others are clipped)."""
    modes = ["wrap" if p else "nearest" for p in periodic]
    f = ndimage.minimum_filter if op == "min" else ndimage.maximum_filter
    return f(a, size=2 * cells + 1, mode=modes)


def _pad(a: np.ndarray, width: int, periodic: Sequence[bool]) -> np.ndarray:
    for ax, per in enumerate(periodic):
        pad = [(0, 0)] * a.ndim
        pad[ax] = (width, width)
        # Edge replication is the same as clipping the neighbourhood for a min or max.
        a = np.pad(a, pad, mode="wrap" if per else "edge")
    return a


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The integers start .. start + count - 1 of every (start, count), concatenated."""
    counts = np.maximum(counts, 0)
    total = int(counts.sum())
    first = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + np.arange(total) - first


def _ring(i: int, k: int) -> np.ndarray:
    """Offsets ``(n, k)`` of the cells at index distance in (i - 1, i] on a k-D grid: the
    Euclidean ball of radius i less that of radius i - 1 (eq. 19 in cells).

    The leading k - 1 coordinates range over the cube; for each, the last coordinate t
    fills (lo, hi] in |t|, hi = isqrt(i^2 - s), lo = isqrt((i - 1)^2 - s) (-1 when the
    smaller ball misses that line), s the leading coordinates' squared norm.
    """
    side = np.arange(-i, i + 1)
    grids = np.meshgrid(*([side] * (k - 1)), indexing="ij")
    lead = np.stack(grids, -1).reshape(-1, k - 1) if grids else np.zeros((1, 0), np.int64)
    s = np.sum(lead * lead, axis=1)
    hi = np.where(s <= i * i, np.sqrt(np.maximum(i * i - s, 0)).astype(np.int64), -1)
    lo = np.where(s <= (i - 1) ** 2, np.sqrt(np.maximum((i - 1) ** 2 - s, 0)).astype(np.int64), -1)
    # The float square root is exact on these small integers up to one unit: fix it.
    for bound, top in ((hi, i * i), (lo, (i - 1) ** 2)):
        ok = bound >= 0
        bound[ok & (bound * bound + s > top)] -= 1
        bound[ok & ((bound + 1) ** 2 + s <= top)] += 1
    # t >= 0 from max(lo + 1, 0) to hi, and t < 0 from -hi to -max(lo + 1, 1).
    pos_start = np.maximum(lo + 1, 0)
    neg_start = -hi
    pos_n = hi - pos_start + 1
    neg_n = hi - np.maximum(lo + 1, 1) + 1
    rows = np.concatenate([np.repeat(np.arange(len(s)), np.maximum(n, 0)) for n in (pos_n, neg_n)])
    last = np.concatenate([_ranges(pos_start, pos_n), _ranges(neg_start, neg_n)])
    return np.concatenate([lead[rows], last[:, None]], axis=1)


#: Elements of one gather of the ball iteration (offsets x poses): bounds its memory.
GATHER_CHUNK = 1 << 20


def _iterate_ball(
    rho0: np.ndarray,
    kap0: np.ndarray,
    step: float,
    periodic: Sequence[bool],
    steps: int,
    inner: tuple[slice, ...],
) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`_iterate` for the Euclidean ball: the same numbers, in work set by the poses
    still improving.

    A ball's min (max) is the previous ball's and that of the ring of cells it adds, so
    step i gathers the ring's O(i^(k-1)) cells around the poses not yet converged only
    (most converge within a few steps). The array is padded as :func:`_pad` pads (wrap on
    periodic axes, edge cells elsewhere: the nearest cell of a clipped neighbourhood is
    inside it, so the min and max are those of the clipped ball), widened as i grows.
    """
    k = rho0.ndim
    sub_shape = rho0[inner].shape
    starts = np.array([s.indices(n)[0] for s, n in zip(inner, rho0.shape, strict=True)])
    coords = np.indices(sub_shape).reshape(k, -1) + starts[:, None]
    rho = rho0[inner].reshape(-1).copy()
    kap = kap0[inner].reshape(-1).copy()
    best = np.zeros(rho.size)
    best_i = np.zeros(rho.size, dtype=np.int64)
    active = np.arange(rho.size)
    width = 0
    for i in range(1, steps + 1):
        if i > width:
            width = max(2 * width, i, 8)
            # (rho, -kappa) side by side: one gather and one min serve both extremes.
            pair = np.stack([_pad(rho0, width, periodic), -_pad(kap0, width, periodic)], -1)
            flat = pair.reshape(-1, 2)
            padded = tuple(n + 2 * width for n in rho0.shape)
            strides = np.array([math.prod(padded[j + 1 :]) for j in range(k)])
            base = (coords + width).T @ strides
        offsets = _ring(i, k) @ strides
        at = base[active]
        low = np.stack([rho[active], -kap[active]], -1)
        chunk = max(1, GATHER_CHUNK // max(1, at.size))
        for c in range(0, offsets.size, chunk):
            idx = at[None, :] + offsets[c : c + chunk, None]
            low = np.minimum(low, np.take(flat, idx, axis=0).min(axis=0))
        r_in, k_in = low[:, 0], -low[:, 1]
        rho[active], kap[active] = r_in, k_in
        r = i * step
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.sqrt(2.0 * r_in * r / (1.0 + 2.0 * k_in * r))  # eq. (24)
            v = np.where(np.isfinite(k_in), v, 0.0)
            better = v > best[active]
            best_i[active[better]] = i
            best[active[better]] = v[better]
            done = np.sqrt(r_in / k_in) <= best[active]  # as in _iterate
        active = active[~done]
        if active.size == 0:
            return best.reshape(sub_shape), best_i.reshape(sub_shape), True
    return best.reshape(sub_shape), best_i.reshape(sub_shape), False


def _clean(seacm: np.ndarray, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SEACM clipped at 0 and NaN as no capability (0); kappa with NaN as infinite."""
    seacm = np.asarray(seacm, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    rho = np.where(np.isnan(seacm), 0.0, np.maximum(seacm, 0.0))
    return rho, np.where(np.isnan(kappa), np.inf, kappa)


def _check(ndim: int, periodic: Sequence[bool], step: float, shape: str) -> None:
    if len(periodic) != ndim:
        raise InputError(f"mcs: {len(periodic)} periodic flags for {ndim} axes")
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"mcs: step must be positive, got {step}")
    if shape not in ("box", "ball"):
        raise InputError(f"mcs: shape must be 'box' or 'ball', got {shape!r}")


def _iterate(
    rho0: np.ndarray,
    kap0: np.ndarray,
    step: float,
    periodic: Sequence[bool],
    shape: Shape,
    steps: int,
    inner: tuple[slice, ...],
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Algorithm 1's loop, for i = 1 .. ``steps``, on the cells ``inner`` of a grid.

    Parameters
    ----------
    rho0, kap0 : array, shape (m_1, ..., m_k) — SEACM and kappa from :func:`_clean`.
    periodic : per axis, whether the filters wrap (else they clip at the array's edge).
    steps : the last i.
    inner : per axis, the cells whose V_max is wanted; the loop stops once all converged.

    Returns
    -------
    best, best_i : arrays, shape of ``rho0[inner]`` — V_max and the i that gave it.
    converged : whether every inner cell converged (ceiling <= best) at some i <= ``steps``.

    A cell that converged is frozen: its V_max is then the largest V_i over i <= i_conv,
    a function of its own neighbourhoods up to i_conv alone. V_j < ceiling_j <= ceiling_i
    for j > i says nothing is lost, and the freeze makes that exact in floating point too,
    so that a cell gets the same bits whatever else is in the array (whole grid or a block
    with its halo) and however long the others keep the loop going.
    """
    if shape == "ball":
        return _iterate_ball(rho0, kap0, step, periodic, steps, inner)
    best = np.zeros_like(rho0[inner])
    best_i = np.zeros(best.shape, dtype=np.int64)
    done = np.zeros(best.shape, dtype=bool)
    rho, kap = rho0, kap0
    for i in range(1, steps + 1):
        # One more cell of box: a 3-wide min/max along every axis (separable, O(N)).
        rho, kap = box_extreme(rho, 1, periodic, op="min"), box_extreme(kap, 1, periodic, op="max")
        rho_in, kap_in = rho[inner], kap[inner]
        r = i * step
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.sqrt(2.0 * rho_in * r / (1.0 + 2.0 * kap_in * r))  # eq. (24)
            v = np.where(np.isfinite(kap_in), v, 0.0)
            better = (v > best) & ~done
            best_i = np.where(better, i, best_i)
            best = np.where(better, v, best)
            done |= np.sqrt(rho_in / kap_in) <= best  # V_j < this ceiling for every j >= i
        if np.all(done):
            return best, best_i, True
    return best, best_i, False


def mcs(
    seacm: np.ndarray,
    kappa: np.ndarray,
    step: float,
    periodic: Sequence[bool],
    *,
    shape: Shape = "box",
    max_steps: int = 1000,
) -> np.ndarray:
    """V_max on a grid by Algorithm 1.

    Parameters
    ----------
    seacm, kappa : array, shape (n_1, ..., n_k) — on the grid's varying axes. NaN (poses
        that could not be evaluated) count as no capability.
    step : the radius increment dq (grid step, in the coordinates' unit).
    periodic : per axis, whether it wraps.
    shape : ``"box"`` (paper) or ``"ball"``.
    max_steps : cap on i.

    Returns
    -------
    array, same shape: the largest V_i over i (0 outside the PCW).
    """
    return mcs_steps(seacm, kappa, step, periodic, shape=shape, max_steps=max_steps).v_max


class MCSSteps(NamedTuple):
    """V_max and, per pose, the i that gave it (0 where V_max = 0): the neighbourhood
    radius r = i * step within which eq. (24) says the robot stops. Arrays of the grid's
    shape."""

    v_max: np.ndarray
    steps: np.ndarray


def mcs_steps(
    seacm: np.ndarray,
    kappa: np.ndarray,
    step: float,
    periodic: Sequence[bool],
    *,
    shape: Shape = "box",
    max_steps: int = 1000,
) -> MCSSteps:
    """:func:`mcs` with the step i that gave each pose its V_max (same parameters)."""
    seacm = np.asarray(seacm)
    kappa = np.asarray(kappa)
    if seacm.shape != kappa.shape:
        raise InputError(f"mcs: seacm {seacm.shape} and kappa {kappa.shape} differ in shape")
    _check(seacm.ndim, periodic, step, shape)
    rho0, kap0 = _clean(seacm, kappa)
    whole = (slice(None),) * rho0.ndim
    best, best_i, _ = _iterate(rho0, kap0, step, periodic, shape, max_steps, whole)
    return MCSSteps(best, best_i)


#: Initial halo width (cells) of :func:`mcs_region`; doubled while a block needs more.
HALO = 8

#: Reads SEACM and kappa at the outer product of per-axis grid indices (one int array per
#: axis, of lengths m_1 .. m_k): two arrays of shape (m_1, ..., m_k).
Reader = Callable[[tuple[np.ndarray, ...]], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class _Halo:
    """A block of a grid and the cells within ``depth`` of it.

    index : per axis, int array (m,): the grid indices of block and halo, in order (wrapped
        round a periodic axis, cut at the edge of the others).
    inner : per axis, where the block lies in those m.
    periodic : per axis, whether the filters wrap on the block-and-halo array: only on a
        periodic axis taken whole, where the array is that axis exactly.
    bounded : whether some axis is taken in part; then the array holds every neighbourhood
        of the block's cells for i <= depth only.
    """

    index: tuple[np.ndarray, ...]
    inner: tuple[slice, ...]
    periodic: tuple[bool, ...]
    bounded: bool


def _halo(
    grid_shape: Sequence[int], periodic: Sequence[bool], region: Sequence[slice], depth: int
) -> _Halo:
    index, inner, wraps = [], [], []
    bounded = False
    for n, per, s in zip(grid_shape, periodic, region, strict=True):
        start, stop, _ = s.indices(n)
        if per and stop - start + 2 * depth >= n:
            # The halo would meet itself: take the axis once, and wrap on it as the grid does.
            index.append(np.arange(n))
            inner.append(slice(start, stop))
            wraps.append(True)
        elif per:
            # Not wrapped on the array: its ends are halo edges (see mcs_region).
            index.append(np.arange(start - depth, stop + depth) % n)
            inner.append(slice(depth, depth + stop - start))
            wraps.append(False)
            bounded = True
        else:
            lo, hi = max(0, start - depth), min(n, stop + depth)
            index.append(np.arange(lo, hi))
            inner.append(slice(start - lo, stop - lo))
            wraps.append(False)
            bounded |= lo > 0 or hi < n
    return _Halo(tuple(index), tuple(inner), tuple(wraps), bounded)


def mcs_region(
    read: Reader,
    grid_shape: Sequence[int],
    region: Sequence[slice],
    step: float,
    periodic: Sequence[bool],
    *,
    shape: Shape = "box",
    max_steps: int = 1000,
    depth: int = HALO,
) -> tuple[np.ndarray, np.ndarray, int]:
    """V_max of one block of a grid, from the block and a halo of ``depth`` cells around it:
    bit-identical to the block's part of :func:`mcs` on the whole grid, in memory set by the
    block and its halo.

    A cell's V_max is fixed by its neighbourhoods up to the i at which it converges (see
    :func:`_iterate`). The halo follows the grid: wrapped round periodic axes, cut at the
    grid's edge on the others, so for i <= depth every neighbourhood of a block cell lies
    inside block and halo, and min and max over it are the same numbers. When a block
    cell has not converged by i = depth (nor reached ``max_steps``) the depth is doubled
    and the block done again; a depth of ``max_steps`` or of the grid's longest axis (the
    whole grid) always suffices.

    Filter modes at the array's edge: at a grid edge of a non-periodic axis the filters
    clip (``"nearest"``, edge padding) exactly as in :func:`mcs`. At a halo edge inside the
    grid they clip too, but the mode does not matter there: after i steps it has changed
    only cells within i of that edge, and the block's cells are depth >= i away.

    Parameters
    ----------
    read : gives SEACM and kappa at per-axis grid indices (see :data:`Reader`).
    grid_shape : (n_1, ..., n_k), the whole grid's.
    region : per axis, a slice (step 1): the block.
    step, periodic, shape, max_steps : as for :func:`mcs`.
    depth : the first halo width, in cells.

    Returns
    -------
    best, best_i : arrays, the block's shape — V_max and the i that gave it (as
        :func:`mcs_steps`).
    depth : the halo width that sufficed.
    """
    grid_shape = tuple(int(n) for n in grid_shape)
    _check(len(grid_shape), periodic, step, shape)
    if len(region) != len(grid_shape):
        raise InputError(f"mcs: {len(region)} region slices for {len(grid_shape)} axes")
    if depth < 1:
        raise InputError(f"mcs: depth must be at least 1, got {depth}")
    cap = max(1, min(max_steps, max(grid_shape)))
    depth = min(depth, cap)
    while True:
        h = _halo(grid_shape, periodic, region, depth)
        seacm, kappa = read(h.index)
        want = tuple(len(ix) for ix in h.index)
        if np.shape(seacm) != want or np.shape(kappa) != want:
            raise InputError(f"mcs: read gave {np.shape(seacm)}, {np.shape(kappa)}, not {want}")
        rho0, kap0 = _clean(seacm, kappa)
        steps = min(depth, max_steps) if h.bounded else max_steps
        best, best_i, converged = _iterate(rho0, kap0, step, h.periodic, shape, steps, h.inner)
        if converged or steps >= max_steps:
            return best, best_i, depth
        depth = min(2 * depth, cap)


def grid_axes(da: xr.DataArray) -> tuple[list[str], list[bool], float]:
    """The varying grid axes of a workspace variable: their names, whether each wraps, and
    the radius increment dq of Algorithm 1 (the smallest step)."""
    dims = [str(d) for d in da.dims]
    steps = [float(da[d].attrs.get("step", 0.0)) for d in dims]
    if not dims or min(steps) <= 0:
        raise InputError("mcs needs at least one varying grid axis with a step")
    return dims, [bool(da[d].attrs.get("periodic", 0)) for d in dims], min(steps)


def mcs_dataset(ds: xr.Dataset, shape: Shape = "box", max_steps: int = 1000) -> xr.DataArray:
    """V_max from a workspace Dataset holding ``seacm`` and ``kappa`` (see
    :func:`cablecap.workspace.evaluate_grid`), as a labelled DataArray."""
    for need in ("seacm", "kappa"):
        if need not in ds:
            raise InputError(f"mcs needs the {need!r} variable in the dataset")
    dims, periodic, step = grid_axes(ds["seacm"])
    v = mcs(
        ds["seacm"].values, ds["kappa"].values, step, periodic, shape=shape, max_steps=max_steps
    )
    units = ds["seacm"].attrs.get("units", "").replace("/s^2", "/s")
    spec = registry.by_neighbourhood(shape)
    return xr.DataArray(
        v,
        coords=ds["seacm"].coords,
        dims=dims,
        name=spec.name,
        attrs={"long_name": spec.long_name, "units": units, "neighbourhood": shape},
    )
