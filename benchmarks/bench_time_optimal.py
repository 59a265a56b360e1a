"""Exact time-optimal scaling of a 1,000-point spatial path vs TOPP-RA by a general LP
solver, in the same run.

The path: a not-a-knot spline through three poses of the paper's spatial robot (it moves
and turns), rest to rest, on 1,000 grid points, the interpolation scheme. Printed:

- ``cablecap.time_optimal`` without forces (dynamics, W's facets, the limit curve, both
  passes), its parts, and the forces along the profile (bounded least squares per pose);
- the same algorithm written with one ``scipy.optimize.linprog`` (HiGHS) call per LP on
  the same constraint arrays, its time and its traversal time;
- toppra 0.6 (its Cython seidel LPs) on the same canonical arrays, or that it failed.

    python benchmarks/bench_time_optimal.py [--points 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from scipy.optimize import linprog
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

import cablecap
from cablecap import robots
from cablecap.sets import facets
from cablecap.tension_distribution import forces_for

ROBOT = robots.paper_spatial()
#: A bend up, along and back down, turning a little on the way (SEACM > 0 along it).
WAYPOINTS = np.array(
    [
        (0.4, 0.4, 0.3, 0.0, 0.0, 0.0),
        (0.5, 0.6, 0.4, 0.05, 0.0, 0.1),
        (0.6, 0.4, 0.3, 0.0, 0.0, 0.0),
    ]
)


def best(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    """Least wall time of ``repeat`` calls (the machine is shared) and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def wrench_terms(q: np.ndarray) -> tuple[cablecap.Dynamics, cablecap.sets.Facets]:
    d = cablecap.dynamics(ROBOT, q)
    return d, facets(-np.swapaxes(d.L, -1, -2), d.f_min, d.f_max)


class Canonical(toppra.constraint.LinearConstraint):
    """toppra's canonical linear constraint a u + b x + c = v, F v <= g, arrays given."""

    def __init__(self, arrays: tuple[np.ndarray, ...], grid: np.ndarray) -> None:
        super().__init__()
        self.set_discretization_type(toppra.constraint.DiscretizationType.Interpolation)
        self.params = canlinear_colloc_to_interpolate(*arrays, None, None, grid)

    def compute_constraint_params(self, path: object, gridpoints: np.ndarray) -> tuple:
        return self.params


def spline_knots() -> tuple[np.ndarray, np.ndarray]:
    """The waypoints at their chord lengths, as cablecap's spline takes them."""
    chords = np.linalg.norm(np.diff(WAYPOINTS, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(chords)]), WAYPOINTS


def toppra_canonical(path: toppra.SplineInterpolator, grid: np.ndarray, arrays: tuple) -> float:
    algo = toppra.algorithm.TOPPRA(
        [Canonical(arrays, grid)], path, gridpoints=grid, solver_wrapper="seidel"
    )
    return float(algo.compute_trajectory(0.0, 0.0).duration)


def canonical_arrays(ours: cablecap.TimeOptimal) -> tuple[np.ndarray, ...]:
    """a, b, c, F, g of toppra's canonical form (a u + b x + c = w, F w <= g) on the grid."""
    d, h = wrench_terms(ours.curve(ours.s, 0))
    rows = np.where(h.valid[..., None], h.normals, 0.0)
    a = np.einsum("nij,nj->ni", d.M, ours.dq)
    b = np.einsum("nij,nj->ni", d.M, ours.ddq) + d.coriolis(ours.dq)
    return a, b, d.G, rows, np.where(h.valid, h.offsets, 1.0)


def linprog_topp_ra(grid: np.ndarray, arrays: tuple[np.ndarray, ...]) -> float:
    """TOPP-RA written with one scipy.optimize.linprog (HiGHS) call per LP: two per point
    backwards (min and max x), one per point forwards (max u); interpolation scheme."""
    a, b, c, f, g = arrays
    ra, rb, rc = (np.einsum("nkd,nd->nk", f, v) for v in (a, b, c))
    rc = g - rc
    ds = np.diff(grid)
    n = grid.size

    def rows(i: int) -> tuple[np.ndarray, np.ndarray]:
        """A (u, x) <= b of step i: point i, and point i+1 at x + 2 ds u."""
        lhs = np.concatenate(
            [np.c_[ra[i], rb[i]], np.c_[ra[i + 1] + 2 * ds[i] * rb[i + 1], rb[i + 1]]]
        )
        return lhs, np.concatenate([rc[i], rc[i + 1]])

    def band(i: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
        lhs, rhs = rows(i)
        step = np.array([[2 * ds[i], 1.0], [-2 * ds[i], -1.0]])
        return np.concatenate([lhs, step]), np.concatenate([rhs, [hi, -lo]])

    bounds = [(None, None), (0, None)]
    k = np.zeros((n, 2))
    for i in range(n - 2, -1, -1):
        lhs, rhs = band(i, *k[i + 1])
        top = linprog([0.0, -1.0], A_ub=lhs, b_ub=rhs, bounds=bounds, method="highs")
        bottom = linprog([0.0, 1.0], A_ub=lhs, b_ub=rhs, bounds=bounds, method="highs")
        k[i] = bottom.x[1], top.x[1]
    x = np.zeros(n)
    for i in range(n - 1):
        lhs, rhs = band(i, *k[i + 1])
        best_u = linprog(
            [-1.0, 0.0], A_ub=lhs, b_ub=rhs, bounds=[(None, None), (x[i], x[i])], method="highs"
        )
        x[i + 1] = min(max(x[i] + 2 * ds[i] * best_u.x[0], k[i + 1, 0]), k[i + 1, 1])
    sd = np.sqrt(x)
    return float(np.sum(2 * ds / (sd[:-1] + sd[1:])))


def timed_or_failed(fn: Callable[[], float]) -> tuple[float, float | None]:
    """Wall time and result of one call; None where toppra found no parametrization."""
    t = time.perf_counter()
    try:
        out: float | None = fn()
    except AttributeError:  # compute_trajectory returned None: toppra gave up
        out = None
    return time.perf_counter() - t, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    n, repeat = args.points, args.repeat
    print(f"{platform.machine()} Python {platform.python_version()}, {ROBOT.name}, {n} points")

    cablecap.time_optimal(ROBOT, WAYPOINTS, n, with_forces=False)  # compile outside timing
    t_ours, ours = best(
        lambda: cablecap.time_optimal(ROBOT, WAYPOINTS, n, with_forces=False), repeat
    )
    assert isinstance(ours, cablecap.TimeOptimal)
    q_path = ours.curve(ours.s, 0)
    t_terms, _ = best(lambda: wrench_terms(q_path), repeat)
    t_forces, _ = best(lambda: forces_for(ROBOT, q_path, ours.qdot, ours.qddot), 1)
    print(
        f"cablecap.time_optimal      {t_ours * 1e3:9.1f} ms  ({t_ours / n * 1e6:.0f} us/point: "
        f"dynamics + facets {t_terms * 1e3:.0f} ms, limit curve + passes "
        f"{(t_ours - t_terms) * 1e3:.0f} ms); traversal time {ours.duration:.6f} s"
    )
    print(f"  + forces along it (bounded least squares per pose) {t_forces * 1e3:.0f} ms")
    steps = np.arange(n - 1)
    print(
        f"  steps on a facet of W: {int(ours.active[steps].sum())} of {n - 1}; the others join "
        f"the braking curve: {int(ours.successor.sum())}"
    )

    arrays = canonical_arrays(ours)
    t_lp, dur_lp = best(lambda: linprog_topp_ra(ours.s, arrays), 1)
    assert isinstance(dur_lp, float)
    print(
        f"TOPP-RA, one linprog per LP {t_lp * 1e3:8.1f} ms  (cablecap {t_lp / t_ours:.0f}x faster);"
        f" traversal time {dur_lp:.6f} s, relative difference "
        f"{abs(ours.duration - dur_lp) / dur_lp:.1e}"
    )
    path = toppra.SplineInterpolator(*spline_knots())
    t_tp, dur_tp = timed_or_failed(lambda: toppra_canonical(path, ours.s, arrays))
    if dur_tp is None:
        print(f"toppra, canonical arrays    {t_tp * 1e3:8.1f} ms  failed: no parametrization")
    else:
        print(
            f"toppra, canonical arrays    {t_tp * 1e3:8.1f} ms  (its passes alone); traversal "
            f"time {dur_tp:.6f} s, relative difference {abs(ours.duration - dur_tp) / dur_tp:.1e}"
        )


if __name__ == "__main__":
    main()
