"""Tension distribution per pose: every method of cablecap.tensions vs one
``scipy.optimize.linprog`` call per pose, measured in the same run.

For each of the paper's robots, n random feasible motions (forces drawn uniformly within
the bounds, the acceleration by forward dynamics, as in tests/test_tensions.py) are solved
by every method in one batched call (the dynamics included, compilation excluded: one
warm-up call first), best of ``--repeat`` (the machine may be shared). The baseline solves
the same min-sum LP pose by pose with ``scipy.optimize.linprog`` (HiGHS) on the first
``--sample`` poses, given A, w and the bounds (its dynamics not counted, which favours it),
best of ``--repeat`` too. Also printed: how often the closed forms find forces at these
feasible points (the exact methods always do).

    python benchmarks/bench_tensions.py [--n 10000] [--sample 300] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from scipy.optimize import linprog

import cablecap
from cablecap import robots

METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")


def motions(robot: cablecap.Robot, n: int, seed: int = 0):
    """q, qdot, qddot of n feasible motions, and A = -L^T, w, f_min, f_max at them."""
    rng = np.random.default_rng(seed)
    if robot.dof == 2:
        q = rng.uniform(-np.pi, np.pi, (n, 2))
        qdot = rng.normal(0.0, 2.0, (n, 2))
    else:
        q = np.concatenate([rng.uniform(0.2, 0.8, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))], 1)
        qdot = rng.normal(0.0, 0.5, (n, robot.dof))
    dyn = cablecap.dynamics(robot, q)
    f = rng.uniform(dyn.f_min, dyn.f_max)
    a = -np.swapaxes(dyn.L, -1, -2)
    w = np.einsum("ndm,nm->nd", a, f)
    qddot = np.linalg.solve(dyn.M, (w - dyn.coriolis(qdot) - dyn.G)[..., None])[..., 0]
    return q, qdot, qddot, a, w, dyn.f_min, dyn.f_max


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench(robot: cablecap.Robot, n: int, sample: int, repeat: int) -> None:
    q, qdot, qddot, a, w, lo, hi = motions(robot, n)
    k = min(sample, n)

    def baseline() -> None:
        for i in range(k):
            res = linprog(
                np.ones(robot.n_cables),
                A_eq=a[i],
                b_eq=w[i],
                bounds=np.stack([lo[i], hi[i]], axis=-1),
                method="highs",
            )
            if res.status != 0:
                raise RuntimeError(f"linprog failed at feasible pose {i}: {res.message}")

    base = best_of(repeat, baseline) / k * 1e6
    dyn_us = best_of(repeat, lambda: cablecap.dynamics(robot, q)) / n * 1e6
    print(
        f"\n{robot.name} (d = {robot.dof}, m = {robot.n_cables}), {n:,} feasible motions; "
        f"dynamics alone {dyn_us:.2f} us/pose"
    )
    print(f"  {'scipy linprog per pose':<34} {base:9.1f} us/pose  (on {k} poses)    1.0x")
    for method in METHODS:
        cablecap.tensions(robot, q, qdot, qddot, method=method)  # warm-up

        def run(method: str = method) -> None:
            cablecap.tensions(robot, q, qdot, qddot, method=method)

        us = best_of(repeat, run) / n * 1e6
        found = cablecap.tensions(robot, q, qdot, qddot, method=method).feasible.mean()
        print(
            f"  tensions({method!r}){'':<{20 - len(method)}} {us:9.2f} us/pose  "
            f"(found {100 * found:5.1f} %)  {base / us:7.0f}x"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=10_000, help="motions per robot")
    parser.add_argument("--sample", type=int, default=300, help="poses for the linprog baseline")
    parser.add_argument("--repeat", type=int, default=3, help="timings per method (best kept)")
    args = parser.parse_args()
    print(
        f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
    for robot in (robots.paper_planar(), robots.paper_spatial()):
        bench(robot, args.n, args.sample, args.repeat)


if __name__ == "__main__":
    main()
