"""The braking speed of a line to the continuous problem's precision: the maximum-
deceleration curve, integrated finely, and bisection on the starting speed.

The certificate of :mod:`cablecap.braking` is exact on its grid of the line but converges
at first order in the step. Where the fastest way to rest is to decelerate as hard as the
wrench set allows at every state (the common case: no stretch where the robot must first
speed up), the continuous answer is the largest v for which the curve

    dx/ds = 2 u_min(s, x),   x(0) = v^2,   x = sd^2,

(u_min the least sdd of the feasible polygon at (s, x), the facets of W as rows
``a u + b x <= c``, :mod:`cablecap._phase_plane`) stays feasible until x reaches 0 at a
pose that can be held, within the line's bounds. Curves from larger v lie above those
from smaller v (they cannot cross), so that is a threshold in v, found here by bisection.

Integration. The rows are evaluated at :data:`FINE` + 1 points of the line (the compiled
dynamics and facets, like the certificate's) and interpolated linearly between them, so
the curve sees W to second order in the spacing (1e-8 relative at the default); each cell
is one classical Runge-Kutta step, which is exact to fourth order where u_min is smooth,
second order across a change of the active facet. Every stage's state must be feasible
(every row within the tolerance of W's size); the crossing of x = 0 is placed linearly in
the last cell and the pose there must be held (G + w_ext in W, within the tolerance).

Bisection. All lines and :data:`CANDIDATES` speeds a line at once, for :data:`ROUNDS`
rounds: each round keeps the largest candidate that came to rest and the next above it,
so the bracket shrinks (CANDIDATES + 1)-fold a round, to about 1e-8 of its start. The
result is the lower end, a curve that was integrated to rest.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from ._phase_plane import Rows, mirrored, u_range, x_range

#: Intervals of the fine grid of a line (its rows interpolated linearly between points).
FINE = 4096

#: Speeds tried per line and round of the bisection.
CANDIDATES = 15

#: Rounds of the bisection: the bracket shrinks (CANDIDATES + 1)^ROUNDS = 2^24-fold.
ROUNDS = 6

#: The first bracket, as fractions of the certificate's speed (its first-order error is
#: a few per cent at the default steps, and the certificate is below the continuous
#: speed, up to second order, where this curve is the fastest stop).
BRACKET = (0.9, 1.25)


class FineRows(NamedTuple):
    """The phase-plane rows of lines ``(p,)`` at FINE + 1 points ``s (p, FINE+1)``:
    ``rows`` with arrays ``(p, FINE+1, 2, H)``, the tolerance ``tol (p, FINE+1)``."""

    s: np.ndarray
    rows: Rows
    tol: np.ndarray


#: ``(index (P,), s (P,)) -> (rows (P, 2, H), tolerance (P,))`` of lines ``index`` at
#: distances s along them.
RowsAt = Callable[[np.ndarray, np.ndarray], tuple[Rows, np.ndarray]]


class Polished(NamedTuple):
    """What :func:`polish` returns for lines ``(p,)``: the speed and the distance at which
    the maximum-deceleration curve from it rests, and whether that curve is the line's
    (``used``: it came to rest from the bracket's lower end)."""

    speed: np.ndarray
    distance: np.ndarray
    used: np.ndarray


def fine_rows(rows_at: RowsAt, horizon: np.ndarray) -> FineRows:
    """The rows of lines ``(p,)`` on their horizons [0, horizon] at :data:`FINE` + 1 points."""
    p, fine = horizon.shape[0], FINE
    s = horizon[:, None] * (np.arange(fine + 1) / fine)[None, :]
    rows, tol = rows_at(np.repeat(np.arange(p), fine + 1), s.reshape(-1))
    a, b, c = (r.reshape(p, fine + 1, *r.shape[1:]) for r in rows)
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
    return FineRows(s, shaped, tol.reshape(p, fine + 1))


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


def integrate(grid: FineRows, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether the maximum-deceleration curves from speeds ``v (p, J)`` come to rest at a
    held pose within the grid's horizon, and where ``(p, J)`` (NaN where not)."""
    x = v**2
    alive = np.ones(v.shape, dtype=bool)
    rest = np.full(v.shape, np.nan)
    _, ok = _slope(*_lerp(grid, 0, 0.0), x)
    alive &= ok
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
        alive &= ~moving | (ok1 & ((guess <= 0) | ok2) & ((step <= 0) | ok3))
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
        x = np.where(moving, np.maximum(step, 0.0), x)
    return alive & ~np.isnan(rest), rest


def polish(grid: FineRows, speed: np.ndarray) -> Polished:
    """The maximum-deceleration threshold of lines ``(p,)`` with the certificate's speeds
    ``speed (p,)`` (> 0), bracketed by :data:`BRACKET` and by the limit curve's speed at
    s = 0 (no speed above it is feasible there)."""
    _, x_top = x_range(Rows(*(r[:, 0] for r in grid.rows)))
    top = np.sqrt(np.maximum(x_top, 0.0))
    lo = BRACKET[0] * speed
    hi = np.minimum(BRACKET[1] * speed, top)
    stopped, rest = integrate(grid, np.stack([lo, hi], axis=1))
    used = stopped[:, 0]
    best, dist = lo.copy(), rest[:, 0].copy()
    # Where even the top of the bracket stops, the threshold is the top (the limit curve
    # at the start, or the bracket's end: the certificate was far too low).
    whole = used & stopped[:, 1]
    best[whole], dist[whole] = hi[whole], rest[whole, 1]
    open_ = used & ~whole
    frac = np.arange(1, CANDIDATES + 1) / (CANDIDATES + 1)
    for _ in range(ROUNDS):
        if not np.any(open_):
            break
        idx = np.flatnonzero(open_)
        v = best[idx, None] + (hi[idx] - best[idx])[:, None] * frac[None, :]
        sub = FineRows(grid.s[idx], Rows(*(r[idx] for r in grid.rows)), grid.tol[idx])
        ok, at = integrate(sub, v)
        # The largest candidate that came to rest, and the next above it.
        last = np.where(ok.any(axis=1), CANDIDATES - 1 - np.argmax(ok[:, ::-1], axis=1), -1)
        some = last >= 0
        rows_ = np.arange(idx.size)
        new_lo = np.where(some, v[rows_, np.maximum(last, 0)], best[idx])
        new_hi = np.where(
            last + 1 < CANDIDATES, v[rows_, np.minimum(last + 1, CANDIDATES - 1)], hi[idx]
        )
        dist[idx[some]] = at[rows_[some], last[some]]
        best[idx], hi[idx] = new_lo, new_hi
    return Polished(best, dist, used)
