"""The compiled core of :mod:`cablecap.braking`: the facet rows of the phase plane at points
along the lines, and the backward (controllable sets) and forward (the stop) passes over
them as one batch-last program (``jax.lax.scan`` over the steps), run through
:func:`cablecap._batch.batched`."""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._phase_plane import Rows, point_rows
from .model import Robot
from .sets import Facets

#: Relative slack of the forward pass's stop test (rounding of a one-point interval).
ROUNDING = 1e-7


class Points(NamedTuple):
    """What the phase plane needs at a batch of points ``(...)`` along the lines: the facets
    of W (normals ``(..., F, n)``, offsets and valid ``(..., F)``), M ``(..., n, d)``, the
    Christoffel symbols N ``(..., n, d, d)``, G + w_ext ``(..., n)``, the feasibility
    tolerance ``(...)`` (``braking.FEASIBILITY_RTOL`` times W's size; -inf where W is
    undefined) and whether W is undefined there (``bad (...)``: a cable without
    direction). n = d but for a robot with unbounded joint actuators, whose rows U the
    free actuators meet (:func:`cablecap.tension_distribution.quotient_generators`): then
    the rows R of M, N and G, and W's facets in those rows."""

    normals: Any
    offsets: Any
    valid: Any
    mass: Any
    christoffel: Any
    load: Any
    tol: Any
    bad: Any


def facet_rows(pts: Points, u: Any) -> tuple[Rows, Any]:
    """Facet rows ``(..., 2, H)`` of points ``pts (...)`` along directions ``u (..., d)``
    and whether each point is held at rest ``(...)``; numpy or JAX arrays alike."""
    xp = jnp if isinstance(pts.normals, jax.Array) else np
    wa = xp.einsum("...ij,...j->...i", pts.mass, u)
    wb = xp.einsum("...j,...ijk,...k->...i", u, pts.christoffel, u)
    lead = pts.offsets.shape[:-1]
    flat = [(-1, *x.shape[len(lead) :]) for x in (pts.normals, pts.offsets, pts.valid)]
    hrep = Facets(*(x.reshape(f) for x, f in zip(pts[:3], flat, strict=True)))
    d = wa.shape[-1]  # the rows of W (d, or those unbounded actuators leave)
    rows = point_rows(hrep, wa.reshape(-1, d), wb.reshape(-1, d), pts.load.reshape(-1, d))
    rows = Rows(*(r.reshape(*lead, *r.shape[1:]) for r in rows))
    keep = ~pts.bad[..., None, None]
    rows = Rows(
        xp.where(keep, rows.a, 0.0), xp.where(keep, rows.b, 0.0), xp.where(keep, rows.c, -1.0)
    )
    # (u, x) = (0, 0) satisfies every row: G (+ w_ext) in W.
    held = xp.all(rows.c >= -pts.tol[..., None, None], axis=(-2, -1))
    return rows, held


def fm(up: tuple[Any, Any, Any], down: tuple[Any, Any, Any]) -> tuple[Any, Any, Any]:
    """Fourier-Motzkin elimination of u between rows bounding it above (``up``: a, b, c,
    each ``(R, p)``, a >= 0) and below (``down``: a <= 0), batch last: every pair gives
    ``(beta b_p + alpha b_q) x <= beta c_p + alpha c_q`` (alpha = a_p, beta = -a_q), as in
    :func:`~cablecap._phase_plane.x_range`. Returns the bounds ``lo, hi (p,)`` of x they
    give and whether one reads ``0 x <= negative`` (``broken (p,)``)."""
    alpha, beta = up[0][:, None], -down[0][None, :]
    coef = beta * up[1][:, None] + alpha * down[1][None, :]
    rhs = beta * up[2][:, None] + alpha * down[2][None, :]
    return interval(coef, rhs, (0, 1))


def interval(coef: Any, rhs: Any, axes: tuple[int, ...]) -> tuple[Any, Any, Any]:
    """The x-interval of ``coef x <= rhs`` over ``axes``, and whether one is broken."""
    ratio = rhs / coef
    hi = jnp.min(jnp.where(coef > 0, ratio, jnp.inf), axis=axes)
    lo = jnp.max(jnp.where(coef < 0, ratio, -jnp.inf), axis=axes)
    return lo, hi, jnp.any((coef == 0) & (rhs < 0), axis=axes)


def join(*parts: tuple[Any, Any, Any]) -> tuple[Any, Any]:
    """The intersection of x-intervals ``(lo, hi, broken)``: ``(inf, -inf)`` where empty
    by a broken row (as :func:`~cablecap._phase_plane.x_range` returns it)."""
    lo = functools.reduce(jnp.maximum, [p[0] for p in parts])
    hi = functools.reduce(jnp.minimum, [p[1] for p in parts])
    broken = functools.reduce(jnp.logical_or, [p[2] for p in parts])
    return jnp.where(broken, jnp.inf, lo), jnp.where(broken, -jnp.inf, hi)


class Stop(NamedTuple):
    """What :func:`passes` returns for lines ``(p,)``: x = sd^2 at s = 0 (the braking
    speed squared, 0 where none), x and u = sdd of the stop at the grid points
    ``(p, n+1)`` (0 from the stop on) and the index of the point where it rests (n+1
    where it does not)."""

    x0: Any
    x: Any
    u: Any
    stop: Any


def passes(robot: Robot, *arrays: Any) -> Stop:
    """Both passes over lines ``(p,)`` of n+1 points each, a batch-last kernel for
    :func:`cablecap._batch.batched` (so compiled once per size and robot structure, and
    kept on disk): the fields of :class:`Points` ``(n+1, ..., p)``, the directions
    ``u (d, p)``, the steps ``h = 2 ds (p,)`` and, static, ``columns``, the row pairs to
    eliminate (the others are no facet at any point, see :func:`columns`). It builds the
    facet rows at every point, the controllable sets from the last point back
    (``lax.scan``), then the quickest stop forward (another scan), with the lines on the
    last axis (XLA vectorises along it). The robot's numbers are not used.

    A step's constraints on (u, x), x = x_i and u = sdd constant on it (x_i+1 = x + h u):
    W at its start and at its end (Pham & Pham's interpolation scheme), ``S`` below, and
    x_i+1 in a target [lo, hi], ``T``: the rows h u + x <= hi and -h u - x <= -lo. The
    projection on x by Fourier-Motzkin takes every pair of an upper and a lower bound on u;
    the pairs within S do not depend on the target, and those with a row of T are affine
    in it, so each step eliminates S once (not once per target, as two calls of
    :func:`~cablecap._phase_plane.x_range` would: the same numbers, half the work).

    Backward: at the last point only rest is allowed (where it is held). From point i the
    robot may reach K_i+1's interval, or stop exactly at point i+1 where that is held: two
    projections. Their union is kept as one interval where they overlap, else the one
    reaching the higher speed (so K_i may lose slow speeds it has: the sets stay inside
    the true ones).

    Forward: from x0 = max K_0, at each step rest at the next point where the step allows
    it, else the most deceleration that keeps x_i+1 in K_i+1.
    """
    *fields, u, h, columns = arrays
    pts = Points(*(jnp.moveaxis(x, -1, 0) for x in fields))
    points = pts.offsets.shape[1]
    rows, held = facet_rows(pts, jnp.broadcast_to(u.T[:, None, :], (*pts.load.shape[:-1], len(u))))
    # (steps, 2, R, lines): W at the start of each step beside W at its end, with the
    # end's u-coefficient a + h b (x_i+1 = x_i + h u there).
    pick = np.asarray(columns)
    a, b, c = (jnp.moveaxis(r[..., pick], 0, -1) for r in rows)
    end_a = a[1:] + h * b[1:]
    flip = end_a[:, 0] < 0
    end = [jnp.where(flip[:, None], x[:, ::-1], x) for x in (end_a, b[1:], c[1:])]
    sa, sb, sc = (jnp.concatenate([x[:-1], e], axis=2) for x, e in zip((a, b, c), end, strict=True))
    held = held.T
    zero = jnp.zeros_like(h)

    def own(i: jax.Array) -> tuple[Any, Any, Any]:
        """The x-bounds of the pairs within S of step i, its free rows' among them."""
        free = sa[i] == 0
        alone = interval(jnp.where(free, sb[i], 0.0), jnp.where(free, sc[i], 0.0), (0, 1))
        pairs = fm((sa[i, 0], sb[i, 0], sc[i, 0]), (sa[i, 1], sb[i, 1], sc[i, 1]))
        return join(alone, pairs) + (jnp.zeros_like(h, dtype=bool),)

    def target(
        i: jax.Array, base: tuple[Any, Any, Any], lo: jax.Array, hi: jax.Array
    ) -> tuple[Any, Any]:
        """The x-interval of step i's polygon with x_i+1 in [lo, hi], S's own bounds
        ``base`` (:func:`own`) given."""
        alpha, beta = sa[i, 0], -sa[i, 1]
        # T's upper row (h, 1, hi) with S's lower rows, S's upper rows with T's lower row
        # (-h, -1, -lo), and T's two rows together (0 x <= h hi - h lo).
        first = interval(beta + h * sb[i, 1], beta * hi + h * sc[i, 1], (0,))
        second = interval(h * sb[i, 0] - alpha, h * sc[i, 0] + alpha * -lo, (0,))
        both = (jnp.full_like(h, -jnp.inf), jnp.full_like(h, jnp.inf), h * hi + h * -lo < 0)
        return join(base, first, second, both)

    def back(nxt: tuple[jax.Array, jax.Array], i: jax.Array) -> Any:
        lo1, hi1 = nxt
        base = own(i)
        a_lo, a_hi = target(i, base, lo1, hi1)
        b_lo, b_hi = target(i, base, zero, zero)
        a_ok = (lo1 <= hi1) & (jnp.maximum(a_lo, 0.0) <= a_hi)
        b_ok = held[i + 1] & (jnp.maximum(b_lo, 0.0) <= b_hi)
        a_lo, b_lo = jnp.maximum(a_lo, 0.0), jnp.maximum(b_lo, 0.0)
        merge = a_ok & b_ok & (a_lo <= b_hi) & (b_lo <= a_hi)
        use_b = b_ok & ~merge & (~a_ok | (b_hi > a_hi))
        lo = jnp.where(merge, jnp.minimum(a_lo, b_lo), jnp.where(use_b, b_lo, a_lo))
        hi = jnp.where(merge, jnp.maximum(a_hi, b_hi), jnp.where(use_b, b_hi, a_hi))
        empty = ~(a_ok | b_ok)
        lo, hi = jnp.where(empty, jnp.inf, lo), jnp.where(empty, -jnp.inf, hi)
        return (lo, hi), (lo, hi)

    last = (jnp.full_like(h, jnp.inf), jnp.full_like(h, -jnp.inf))
    _, (lo, hi) = jax.lax.scan(back, last, jnp.arange(points - 1), reverse=True)
    lo, hi = jnp.concatenate([lo, last[0][None]]), jnp.concatenate([hi, last[1][None]])
    x0 = jnp.where(held[0] & (lo[0] <= hi[0]), hi[0], 0.0)

    def u_range(i: jax.Array, x: jax.Array, lo: jax.Array, hi: jax.Array) -> tuple[Any, Any]:
        """The interval of u of step i at x with x_i+1 in [lo, hi], as
        :func:`~cablecap._phase_plane.u_range` gives it."""
        up, down = sa[i, 0] > 0, sa[i, 1] < 0
        top = jnp.where(up, (sc[i, 0] - sb[i, 0] * x) / sa[i, 0], jnp.inf)
        bottom = jnp.where(down, (sc[i, 1] - sb[i, 1] * x) / sa[i, 1], -jnp.inf)
        top = jnp.minimum(jnp.min(top, axis=0), (hi - 1.0 * x) / h)
        bottom = jnp.maximum(jnp.max(bottom, axis=0), (-lo - -1.0 * x) / -h)
        return bottom, top

    def forward(now: tuple[jax.Array, jax.Array], i: jax.Array) -> Any:
        xi, stop = now
        live = stop == points
        r_lo, r_hi = u_range(i, xi, zero, zero)
        # Rounding may leave the one-point interval of a stop that K_i+1 promised empty.
        ends = held[i + 1] & (r_lo - r_hi <= ROUNDING * (1.0 + jnp.abs(r_lo)))
        g_lo, _ = u_range(i, xi, lo[i + 1], hi[i + 1])
        step_u = jnp.where(ends, -xi / h, g_lo)
        nxt = jnp.minimum(jnp.maximum(xi + h * step_u, lo[i + 1]), hi[i + 1])
        nxt = jnp.where(ends, 0.0, nxt)
        ui = jnp.where(ends, step_u, (nxt - xi) / h)
        stop = jnp.where(live & ends, i + 1, stop)
        nxt, ui = jnp.where(live, nxt, 0.0), jnp.where(live, ui, 0.0)
        return (nxt, stop), (ui, nxt)

    first = (x0, jnp.where(x0 > 0, points, 0))
    (_, stop), (us, xs) = jax.lax.scan(forward, first, jnp.arange(points - 1))
    x = jnp.concatenate([x0[None], xs])
    u_s = jnp.concatenate([us, zero[None]])
    return Stop(x0, x, u_s, stop)


def columns(valid: np.ndarray, d: int) -> tuple[int, ...]:
    """The row pairs of :func:`~cablecap._phase_plane.point_rows` that are a facet at some
    point of ``valid (..., F)``: the others bound nothing (0 u + 0 x <= FREE), so the
    eliminations leave them out (where W is full-dimensional, its d null directions).
    The first pair is always kept: it carries a point's 0 u + 0 x <= -1 where W is
    undefined."""
    cross = (valid.shape[-1] - 2 * d) // 2
    keep = valid[..., np.r_[0:cross, 2 * cross : 2 * cross + d]].reshape(-1, cross + d).any(0)
    keep[0] = True
    return tuple(int(k) for k in np.flatnonzero(keep))
