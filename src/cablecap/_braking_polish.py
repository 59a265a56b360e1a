"""The braking speed of a line to the continuous problem's precision: the maximum-
deceleration curve, integrated finely, and bisection on the starting speed.

The certificate of :mod:`cablecap.braking` is exact on its grid of the line but converges
at first order in the step. Where the fastest way to rest is to take the least acceleration the
wrench set allows at every state (a deceleration, or where the Coriolis term needs one,
the least acceleration along the line), the continuous answer is the largest v for which the curve

    dx/ds = 2 u_min(s, x),   x(0) = v^2,   x = sd^2,

(u_min the least sdd of the feasible polygon at (s, x), the facets of W as rows
``a u + b x <= c``, :mod:`cablecap._phase_plane`) stays feasible until x reaches 0 at a
pose that can be held, within the line's bounds. Curves from larger v lie above those
from smaller v (they cannot cross), so that is a threshold in v, found here by bisection.

Integration. The rows are evaluated at the points of a grid of the line (the compiled
dynamics and facets, like the certificate's) and interpolated linearly between them, each
facet pair kept in the orientation of one normal along the line (the pairs are ordered by
the sign of their u coefficient, which flips at the limit curve's tip; interpolating
across the flip was an error of a whole cell). Each cell is one exponential step: with the
row that bounds u from below at the cell's middle, dx/ds is linear in x and is solved
exactly (second order, and stable where that row's u coefficient is small and the curve is
pulled onto it fast). The states at both ends of a cell and the predicted one at its
middle must be feasible (every row within the tolerance of W's size); the crossing of
x = 0 is placed linearly in the last cell and the pose there must be held (G + w_ext in
W, within the tolerance).

Bisection, twice. All lines and :data:`CANDIDATES` speeds a line at once: each round keeps
the largest candidate that came to rest and the next above it, so the bracket shrinks
(CANDIDATES + 1)-fold a round. First on :data:`FINE` even cells from :data:`BRACKET`
times the certificate's speed; then, within :data:`SECOND` of that speed, on a grid with
half of its points near where the curve just above the threshold failed: the error of a
fixed grid is first order there (the curve meets the limit within a cell), and this
grid's spacing there is 1/64 of the first's. The result is the bracket's lower end, a
curve that was integrated to rest. Measured on the planar robot's line of
``tests/test_braking_exact.py`` against a bisection of its independent reference: 5.6e-7
relative at the default, 3e-8 with 4 times the points.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ._phase_plane import Rows, mirrored, u_range, x_range

#: Intervals of the fine grids of a line (its rows interpolated linearly between points).
FINE = 4096

#: Speeds tried per line and round of the bisection.
CANDIDATES = 15

#: Rounds of the bisection on the first grid and on the second: the bracket shrinks
#: (CANDIDATES + 1)-fold a round, from 0.35 to 1e-4 of the speed, then from 2e-3 to 2e-9.
ROUNDS = (3, 5)

#: The second pass's window: half of its points within this fraction of the horizon of
#: where the first pass's curve failed.
WINDOW = 1.0 / 64

#: The second pass's bracket: the first pass's speed times 1 -+ this.
SECOND = 1e-3

#: The first bracket, as fractions of the certificate's speed (its first-order error is
#: a few per cent at the default steps, and the certificate is below the continuous
#: speed, up to second order, where this curve is the fastest stop).
BRACKET = (0.9, 1.25)


class FineRows(NamedTuple):
    """The phase-plane rows of lines ``(p,)`` at points ``s (p, N+1)`` (ascending):
    ``rows`` with arrays ``(p, N+1, 2, H)``, the tolerance ``tol (p, N+1)``."""

    s: np.ndarray
    rows: Rows
    tol: np.ndarray

    def take(self, index: np.ndarray) -> FineRows:
        """The rows of lines ``index``."""
        return FineRows(self.s[index], Rows(*(r[index] for r in self.rows)), self.tol[index])


#: ``(index (P,), s (P,)) -> (rows (P, 2, H), tolerance (P,))`` of lines ``index`` at
#: distances s along them.
RowsAt = Callable[[np.ndarray, np.ndarray], tuple[Rows, np.ndarray]]


class Polished(NamedTuple):
    """What :func:`polish` returns for lines ``(p,)``: the speed and the distance at which
    the maximum-deceleration curve from it rests, whether that curve is the line's
    (``used``: it came to rest from the bracket's lower end), and where the curve from the
    bracket's upper end failed (``fail``, NaN where it did not)."""

    speed: np.ndarray
    distance: np.ndarray
    used: np.ndarray
    fail: np.ndarray


class Flight(NamedTuple):
    """What :func:`integrate` returns for curves ``(p, J)``: whether each came to rest at a
    held pose, where it rests and where it failed (NaN where it did not)."""

    ok: np.ndarray
    rest: np.ndarray
    fail: np.ndarray


def uniform(horizon: np.ndarray, cells: int) -> np.ndarray:
    """``cells`` + 1 evenly spaced points ``(p, cells+1)`` of [0, horizon (p,)]."""
    return horizon[:, None] * (np.arange(cells + 1) / cells)[None, :]


def refined(horizon: np.ndarray, around: np.ndarray, cells: int) -> np.ndarray:
    """``cells`` + 2 points ``(p, cells+2)`` of [0, horizon]: half of them evenly spaced,
    half within :data:`WINDOW` times the horizon of ``around (p,)``."""
    half = cells // 2
    width = WINDOW * horizon
    lo = np.clip(around - width, 0.0, horizon)
    hi = np.clip(around + width, 0.0, horizon)
    near = lo[:, None] + (hi - lo)[:, None] * (np.arange(half + 1) / half)[None, :]
    return np.sort(np.concatenate([uniform(horizon, cells - half), near], axis=1), axis=1)


def fine_rows(rows_at: RowsAt, s: np.ndarray) -> FineRows:
    """The rows of lines ``(p,)`` at their points ``s (p, N+1)``."""
    p, k = s.shape
    rows, tol = rows_at(np.repeat(np.arange(p), k), s.reshape(-1))
    a, b, c = (r.reshape(p, k, *r.shape[1:]) for r in rows)
    # The rows of a facet pair (normals n and -n) come ordered by the sign of a
    # (_phase_plane.mirrored), which flips where a crosses 0: that is where the limit
    # curve has its tip. Interpolating across a flip would mix a row with its mirror, an
    # error over a whole cell, so the pairs are put back in the order of one normal along
    # the line (a flip is where a and b of the first row change sign together) and
    # mirrored again after each interpolation.
    same = np.abs(np.diff(a[..., 0, :], axis=1)) + np.abs(np.diff(b[..., 0, :], axis=1))
    cross = np.abs(a[:, 1:, 0] + a[:, :-1, 0]) + np.abs(b[:, 1:, 0] + b[:, :-1, 0])
    parity = np.cumsum(cross < same, axis=1) % 2 == 1
    flip = np.concatenate([np.zeros_like(parity[:, :1]), parity], axis=1)[:, :, None, :]
    shaped = Rows(*(np.where(flip, r[:, :, ::-1, :], r) for r in (a, b, c)))
    return FineRows(s, shaped, tol.reshape(p, k))


def _lerp(grid: FineRows, i: int, w: float) -> tuple[Rows, np.ndarray]:
    """The rows ``(p, 1, 2, H)`` and tolerance ``(p, 1)`` at ``s_i + w (s_i+1 - s_i)``."""
    if w == 0.0:
        pick = mirrored(*(r[:, i, None] for r in grid.rows))
        return pick, grid.tol[:, i, None]
    mixed = mirrored(*((1 - w) * r[:, i, None] + w * r[:, i + 1, None] for r in grid.rows))
    return mixed, np.minimum(grid.tol[:, i, None], grid.tol[:, i + 1, None])


def _slope(rows: Rows, tol: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dx/ds = 2 u_min at states x ``(p, J)`` and whether each is feasible: u_min meets
    every row (those free of u included) within ``tol (p, 1)``."""
    xs = np.maximum(x, 0.0)
    with np.errstate(over="ignore"):  # far above the limit curve: lo is +-inf, refused
        lo, _ = u_range(rows, xs)
    u = np.where(np.isfinite(lo), lo, -1e300)
    with np.errstate(invalid="ignore", over="ignore"):
        excess = rows.a * u[..., None, None] + rows.b * xs[..., None, None] - rows.c
    ok = np.max(excess, axis=(-2, -1)) <= tol
    return 2.0 * u, ok & np.isfinite(lo)


def _exponential_step(rows: Rows, x: np.ndarray, guess: np.ndarray, h: np.ndarray) -> np.ndarray:
    """x after a cell of length ``h (p, 1)`` from ``x (p, J)``: with the row that bounds u
    from below at the cell's middle (at the predicted state ``guess``), dx/ds = 2 (c - b x)
    / a is linear in x, p - q x, and is solved exactly with the row at the middle (second
    order in h, and stable where q h is large: near the limit curve's tip a row's a is
    small and the curve is pulled onto the row fast)."""
    xs = np.maximum(guess, 0.0)[..., None]
    down = rows.a[..., 1, :] < 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ratio = np.where(
            down, (rows.c[..., 1, :] - rows.b[..., 1, :] * xs) / rows.a[..., 1, :], -np.inf
        )
    k = np.argmax(ratio, axis=-1)[..., None]
    a, b, c = (
        np.take_along_axis(np.broadcast_to(r[..., 1, :], ratio.shape), k, -1)[..., 0] for r in rows
    )
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q, p = 2 * b / a, 2 * c / a
        qh = q * h
        # (1 - e^-qh) / q, and h where q h is tiny.
        gain = np.where(np.abs(qh) > 1e-12, -np.expm1(-qh) / q, h)
        step = x * np.exp(-qh) + p * gain
    return np.where(np.any(down, axis=-1) & np.isfinite(step), step, -np.inf)


def integrate(grid: FineRows, v: np.ndarray) -> Flight:
    """The maximum-deceleration curves from speeds ``v (p, J)`` on the grid's lines."""
    x = v**2
    alive = np.ones(v.shape, dtype=bool)
    rest = np.full(v.shape, np.nan)
    fail = np.full(v.shape, np.nan)
    _, ok = _slope(*_lerp(grid, 0, 0.0), x)
    alive &= ok
    fail[~ok] = 0.0
    for i in range(grid.s.shape[1] - 1):
        if not np.any(alive & np.isnan(rest)):
            break
        h = (grid.s[:, i + 1] - grid.s[:, i])[:, None]
        here, mid, there = _lerp(grid, i, 0.0), _lerp(grid, i, 0.5), _lerp(grid, i + 1, 0.0)
        k1, ok1 = _slope(*here, x)
        guess = x + 0.5 * h * k1
        _, ok2 = _slope(*mid, guess)
        step = _exponential_step(mid[0], x, guess, h)
        _, ok3 = _slope(*there, step)
        moving = np.isnan(rest)
        # A state below 0 is past the stop: feasibility is judged up to it.
        good = ok1 & ((guess <= 0) | ok2) & ((step <= 0) | ok3)
        fail = np.where(moving & alive & ~good, grid.s[:, i, None], fail)
        alive &= ~moving | good
        crossed = moving & alive & (step <= 0)
        if np.any(crossed):
            with np.errstate(invalid="ignore", divide="ignore"):
                frac = np.clip(x / (x - step), 0.0, 1.0)
            at = grid.s[:, i, None] + frac * h
            # Held where it rests: (u, x) = (0, 0) meets every row of W there.
            for j in zip(*np.nonzero(crossed), strict=True):
                rows, tol = _lerp(grid, i, float(frac[j]))
                held = np.max(-rows.c[j[0], 0]) <= tol[j[0], 0]
                alive[j] &= held
                rest[j] = at[j] if held else np.nan
                fail[j] = np.nan if held else at[j]
        x = np.where(moving, np.maximum(step, 0.0), x)
    return Flight(alive & ~np.isnan(rest), rest, fail)


def polish(
    grid: FineRows, speed: np.ndarray, bracket: tuple[float, float], rounds: int
) -> Polished:
    """The maximum-deceleration threshold of lines ``(p,)`` with the certificate's speeds
    ``speed (p,)`` (> 0), bracketed by ``bracket`` times them and by the limit curve's
    speed at s = 0 (no speed above it is feasible there)."""
    _, x_top = x_range(Rows(*(r[:, 0] for r in grid.rows)))
    top = np.sqrt(np.maximum(x_top, 0.0))
    lo = bracket[0] * speed
    hi = np.minimum(bracket[1] * speed, top)
    ends = integrate(grid, np.stack([lo, hi], axis=1))
    used = ends.ok[:, 0]
    best, dist, fail = lo.copy(), ends.rest[:, 0].copy(), ends.fail[:, 1].copy()
    # Where even the top of the bracket stops, the threshold is the top (the limit curve
    # at the start, or the bracket's end: the certificate was far too low).
    whole = used & ends.ok[:, 1]
    best[whole], dist[whole] = hi[whole], ends.rest[whole, 1]
    open_ = used & ~whole
    frac = np.arange(1, CANDIDATES + 1) / (CANDIDATES + 1)
    for _ in range(rounds):
        if not np.any(open_):
            break
        idx = np.flatnonzero(open_)
        v = best[idx, None] + (hi[idx] - best[idx])[:, None] * frac[None, :]
        got = integrate(grid.take(idx), v)
        # The largest candidate that came to rest, and the next above it.
        last = np.where(got.ok.any(axis=1), CANDIDATES - 1 - np.argmax(got.ok[:, ::-1], axis=1), -1)
        line = np.arange(idx.size)
        some, inner = last >= 0, last + 1 < CANDIDATES
        above = np.minimum(last + 1, CANDIDATES - 1)
        dist[idx[some]] = got.rest[line[some], last[some]]
        fail[idx[inner]] = got.fail[line[inner], above[inner]]
        best[idx] = np.where(some, v[line, np.maximum(last, 0)], best[idx])
        hi[idx] = np.where(inner, v[line, above], hi[idx])
    return Polished(best, dist, used, fail)


def refine(rows_at: RowsAt, horizon: np.ndarray, speed: np.ndarray) -> Polished:
    """:func:`polish` of lines ``(p,)`` on horizons ``horizon (p,)`` from the certificate's
    speeds ``speed (p,)``: on :data:`FINE` evenly spaced cells, then again, within
    :data:`SECOND` of that, on a grid with half its points near where the curve just above
    the threshold failed (the error is largest where the curve meets the limit)."""
    first = polish(fine_rows(rows_at, uniform(horizon, FINE)), speed, BRACKET, ROUNDS[0])
    again = np.flatnonzero(first.used & np.isfinite(first.fail))
    if not again.size:
        return first
    grid = fine_rows(
        lambda index, s: rows_at(again[index], s),
        refined(horizon[again], first.fail[again], FINE),
    )
    second = polish(grid, first.speed[again], (1 - SECOND, 1 + SECOND), ROUNDS[1])
    keep = second.used
    out = Polished(*(x.copy() for x in first))
    for mine, theirs in zip(out, second, strict=True):
        mine[again[keep]] = theirs[keep]
    return out
