"""Maximum controllable speed (MCS) by Algorithm 1, as a neighbourhood filter on a grid.

For a pose q and radius r the MCS bound is eq. (24),

    V(q, r) = sqrt(2 varrho_min r / (1 + 2 kappa_max r)),

with varrho_min the smallest SEACM (clipped at 0) and kappa_max the largest kappa over the
neighbourhood B(q, r) (eq. 19). Algorithm 1 takes r_i = i * dq (dq the grid step) and
keeps the largest V_i over i (REPRODUCTION.md pins this reading).

Neighbourhoods are counted in grid steps on every varying axis, so axes with different
units (m and rad) get i cells each; r_i uses the smallest step (a box of i cells on each
axis contains the ball of radius i * min step in every axis's own unit). Periodic axes
wrap, the others are clipped at the grid's edge. Two shapes:

- ``"box"`` (infinity norm): the setting that reproduces the paper's 7.69 rad/s; each step
  grows the box by one cell, a separable 3-wide min/max filter, so i steps cost O(i N).
- ``"ball"`` (Euclidean, eq. 19 as written): less conservative; step i costs O(i^(d-1) N),
  practical for d <= 3 grids.

Iteration stops when no pose can improve: V_i < sqrt(varrho_min / kappa_max), and that
bound only shrinks as i grows, so once it is below every pose's best V the answer is
final. ``max_steps`` caps the loop (robots without Coriolis terms keep growing).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import xarray as xr
from scipy import ndimage

from ._errors import InputError

Shape = Literal["box", "ball"]


def box_extreme(a: np.ndarray, cells: int, periodic: Sequence[bool], op: str = "min") -> np.ndarray:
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


def _ball(a: np.ndarray, radius: int, op: str, periodic: Sequence[bool]) -> np.ndarray:
    """Min or max of ``a`` over the Euclidean ball of ``radius`` cells around every cell.

    The ball is a union of chords along the last axis: for each offset on the leading axes,
    a 1-D window of half-width ``isqrt(radius^2 - |offset|^2)``. Chords of every half-width
    come from one padded copy by repeated reduction: window w is the three windows w-1
    centred one cell left, on and right (the outer two alone would skip the centre at
    w = 1). A call costs O(radius^(d-1)) array operations.
    """
    reduce = np.minimum if op == "min" else np.maximum
    padded = _pad(a, radius, periodic)
    chords = [padded]  # chords[w][..., x] covers padded cells x .. x + 2w on the last axis
    for _ in range(radius):
        prev = chords[-1]
        chords.append(reduce(reduce(prev[..., :-2], prev[..., 1:-1]), prev[..., 2:]))
    lead = a.ndim - 1
    n_last = a.shape[-1]
    out = None
    rng = range(-radius, radius + 1)
    for offset in np.array(np.meshgrid(*[rng] * lead, indexing="ij")).reshape(lead, -1).T:
        rest = radius * radius - int(np.sum(offset**2))
        if rest < 0:
            continue
        w = math.isqrt(rest)
        idx = tuple(
            slice(radius + o, radius + o + n) for o, n in zip(offset, a.shape[:-1], strict=True)
        ) + (slice(radius - w, radius - w + n_last),)
        out = chords[w][idx] if out is None else reduce(out, chords[w][idx])
    assert out is not None  # offset 0 always qualifies
    return out


def mcs(
    seacm: np.ndarray,
    kappa: np.ndarray,
    step: float,
    periodic: Sequence[bool],
    shape: Shape = "box",
    max_steps: int = 1000,
    return_steps: bool = False,
) -> Any:
    """V_max on a grid by Algorithm 1.

    Parameters
    ----------
    seacm, kappa : array, shape (n_1, ..., n_k) — on the grid's varying axes. NaN (poses
        that could not be evaluated) count as no capability.
    step : the radius increment dq (grid step, in the coordinates' unit).
    periodic : per axis, whether it wraps.
    shape : ``"box"`` (paper) or ``"ball"``.
    max_steps : cap on i.
    return_steps : also return, per pose, the i that gave V_max (0 where V_max = 0): the
        neighbourhood radius r = i * step within which eq. (24) says the robot stops.

    Returns
    -------
    array, same shape: the largest V_i over i (0 outside the PCW); with ``return_steps``
    a tuple (V_max, i).
    """
    seacm = np.asarray(seacm, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    if seacm.shape != kappa.shape:
        raise InputError(f"mcs: seacm {seacm.shape} and kappa {kappa.shape} differ in shape")
    if len(periodic) != seacm.ndim:
        raise InputError(f"mcs: {len(periodic)} periodic flags for {seacm.ndim} axes")
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"mcs: step must be positive, got {step}")
    if shape not in ("box", "ball"):
        raise InputError(f"mcs: shape must be 'box' or 'ball', got {shape!r}")
    rho0 = np.where(np.isnan(seacm), 0.0, np.maximum(seacm, 0.0))
    kap0 = np.where(np.isnan(kappa), np.inf, kappa)
    best = np.zeros_like(rho0)
    best_i = np.zeros(rho0.shape, dtype=np.int64)
    rho, kap = rho0, kap0
    for i in range(1, max_steps + 1):
        if shape == "box":
            # One more cell of box: a 3-wide min/max along every axis (separable, O(N)).
            rho, kap = box_extreme(rho, 1, periodic, "min"), box_extreme(kap, 1, periodic, "max")
        else:
            rho, kap = _ball(rho0, i, "min", periodic), _ball(kap0, i, "max", periodic)
        r = i * step
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.sqrt(2.0 * rho * r / (1.0 + 2.0 * kap * r))  # eq. (24)
            v = np.where(np.isfinite(kap), v, 0.0)
            better = v > best
            best_i = np.where(better, i, best_i)
            best = np.where(better, v, best)
            ceiling = np.sqrt(rho / kap)  # V_j < ceiling for every j >= i
        if np.all(ceiling <= best):
            break
    return (best, best_i) if return_steps else best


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
    v = mcs(ds["seacm"].values, ds["kappa"].values, step, periodic, shape, max_steps)
    units = ds["seacm"].attrs.get("units", "").replace("/s^2", "/s")
    return xr.DataArray(
        v,
        coords=ds["seacm"].coords,
        dims=dims,
        name="mcs" if shape == "box" else "mcs_ball",
        attrs={
            "long_name": f"Maximum controllable speed V_max (Algorithm 1, {shape} neighbourhood)",
            "units": units,
            "neighbourhood": shape,
        },
    )
