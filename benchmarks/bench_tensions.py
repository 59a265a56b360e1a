"""Tension distribution per pose on two 8-cable spatial robots: every method of
cablecap.tensions, and the inverse kinematics alone (cablecap.multibody.cable_lengths), at
10^3 and 10^5 poses, beside WireX's published C++ figures and one
``scipy.optimize.linprog`` call per pose measured in the same run.

The robots are built here from the geometry of WireX's robot files (WireX's library,
``IPAnema.wcrfx`` and ``CoGiRo.wcrfx``): an IPAnema-like fully constrained robot (a 4 x 3 x
2 m frame, a 0.12 m platform whose upper and lower anchors are 0.1 m apart, 10 kg, forces
10-720 N) and a CoGiRo-like suspended one (a 14.5 x 10.6 m frame 5.5 m high, its 1 m
platform hanging below every winch, 100 kg, forces 10-3000 N), point anchors, 6 DoF
(x, y, z, Euler XYZ angles). The motions are feasible by construction (forces drawn
uniformly within the bounds, the acceleration by forward dynamics, as in
tests/test_tensions.py), inside the frame, tilted up to 0.2 rad. Each method solves them
in one batched call (its dynamics included, compilation excluded: one warm-up call
first), best of ``--repeat``; printed per pose: the wall time and the process's CPU time
(all its threads' work: the machine may be shared, so the load average is printed too).
Also printed: how often each method finds forces at these feasible points (the exact
methods always do). The WireX line is the 0.7-2.5 us per pose given for WireX's C++
tension distribution, a reference figure, not measured here. The linprog baseline solves
the min-sum LP pose by pose (HiGHS) on the first ``--sample`` poses, given A, w and the
bounds (its dynamics not counted, which favours it).

    python benchmarks/bench_tensions.py [--sizes 1000 100000] [--repeat 3] [--sample 200]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import jax
import numpy as np
from scipy.optimize import linprog

import cablecap
from cablecap import Attachment, Cable, Link, Robot
from cablecap.multibody import cable_lengths

METHODS = ("closed_form", "improved_closed_form", "min_norm", "min_sum")

#: The figures given for WireX's C++ tension distribution, us per pose: a reference.
WIREX_US = (0.7, 2.5)


def _box_inertia(mass: float, a: float, b: float, c: float) -> tuple[tuple[float, ...], ...]:
    """A uniform a x b x c box's inertia about its centre (kg m^2)."""
    return (
        (mass * (b * b + c * c) / 12, 0.0, 0.0),
        (0.0, mass * (a * a + c * c) / 12, 0.0),
        (0.0, 0.0, mass * (a * a + b * b) / 12),
    )


def _robot(
    name: str,
    bases: list[tuple[float, float, float]],
    anchors: list[tuple[float, float, float]],
    mass: float,
    size: tuple[float, float, float],
    forces: tuple[float, float],
) -> Robot:
    body = Link("platform", "SPATIAL_EULER_XYZ", mass=mass, inertia=_box_inertia(mass, *size))
    cables = tuple(
        Cable(f"cable {i}", (Attachment(0, b), Attachment(1, p)), *forces)
        for i, (b, p) in enumerate(zip(bases, anchors, strict=True), start=1)
    )
    return Robot(name, (body,), cables)


def ipanema_like() -> Robot:
    """IPAnema's frame (WireX's ``IPAnema.wcrfx``: winches at the corners of a 4 x 3 x 2 m
    box) with its 0.12 m platform's anchors split into an upper and a lower square 0.1 m
    apart, cables crossing from the upper winches to the upper anchors."""
    bases = [(x, y, z) for z in (2.0, 0.0) for x, y in ((-2, 1.5), (2, 1.5), (2, -1.5), (-2, -1.5))]
    anchors = [
        (x, y, z)
        for z in (0.05, -0.05)
        for x, y in ((-0.06, 0.06), (0.06, 0.06), (0.06, -0.06), (-0.06, -0.06))
    ]
    return _robot("IPAnema-like", bases, anchors, 10.0, (0.12, 0.12, 0.1), (10.0, 720.0))


def cogiro_like() -> Robot:
    """CoGiRo's winches and platform anchors (WireX's ``CoGiRo.wcrfx``), the platform
    origin at the anchors' mid-height: a suspended robot, every winch above it."""
    bases = [
        (-7.175, -5.244, 5.462),
        (-7.316, -5.103, 5.472),
        (-7.303, 5.236, 5.476),
        (-7.161, 5.373, 5.485),
        (7.182, 5.348, 5.488),
        (7.323, 5.206, 5.499),
        (7.302, -5.133, 5.489),
        (7.161, -5.270, 5.497),
    ]
    anchors = [
        (0.503, -0.493, -0.5),
        (-0.510, 0.351, 0.498),
        (-0.503, -0.270, -0.5),
        (0.496, 0.356, 0.5),
        (-0.503, 0.493, -0.5),
        (0.500, -0.340, 0.499),
        (0.502, 0.275, -0.5),
        (-0.505, -0.346, 0.498),
    ]
    return _robot("CoGiRo-like", bases, anchors, 100.0, (1.0, 1.0, 1.0), (10.0, 3000.0))


#: Per robot, the box its platform's origin is drawn in (m).
WORKSPACE = {
    "IPAnema-like": ((-1.0, -0.7, 0.5), (1.0, 0.7, 1.5)),
    "CoGiRo-like": ((-4.0, -3.0, 1.0), (4.0, 3.0, 3.0)),
}


def motions(robot: Robot, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """q, qdot, qddot of n feasible motions, and A = -L^T, w, f_min, f_max at them."""
    rng = np.random.default_rng(seed)
    lo, hi = WORKSPACE[robot.name]
    q = np.concatenate([rng.uniform(lo, hi, (n, 3)), rng.uniform(-0.2, 0.2, (n, 3))], 1)
    qdot = rng.normal(0.0, 0.3, (n, robot.dof))
    dyn = cablecap.dynamics(robot, q)
    f = rng.uniform(dyn.f_min, dyn.f_max)
    a = -np.swapaxes(dyn.L, -1, -2)
    w = np.einsum("ndm,nm->nd", a, f)
    qddot = np.linalg.solve(dyn.M, (w - dyn.coriolis(qdot) - dyn.G)[..., None])[..., 0]
    return q, qdot, qddot, a, w, dyn.f_min, dyn.f_max


def best_of(repeat: int, fn: Callable[[], object]) -> tuple[float, float]:
    """The least wall and the least CPU time (s) of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def linprog_us(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, k: int) -> float:
    """us per pose of one HiGHS LP per pose on the first k poses."""
    t = time.perf_counter()
    for i in range(k):
        res = linprog(
            np.ones(a.shape[2]),
            A_eq=a[i],
            b_eq=w[i],
            bounds=np.stack([lo[i], hi[i]], axis=-1),
            method="highs",
        )
        if res.status != 0:
            raise RuntimeError(f"linprog failed at feasible pose {i}: {res.message}")
    return (time.perf_counter() - t) / k * 1e6


def bench(robot: Robot, sizes: list[int], repeat: int, sample: int) -> None:
    q, qdot, qddot, a, w, lo, hi = motions(robot, max(sizes))
    base = linprog_us(a, w, lo, hi, min(sample, len(q)))
    print(f"\n{robot.name} (d = {robot.dof}, m = {robot.n_cables}), us per pose, wall / CPU")
    print(f"  {'':<34}" + "".join(f"{f'{n:,} poses':>22}" for n in sizes) + "   found")

    def row(label: str, call: Callable[[int], object], found: str = "") -> None:
        cells = ""
        for n in sizes:
            call(n)  # warm-up: compiles this chunk size
            wall, cpu = best_of(repeat, lambda n=n: call(n))
            cells += f"{wall / n * 1e6:13.3f} / {cpu / n * 1e6:6.3f}"
        print(f"  {label:<34}{cells}   {found}")

    row("cable_lengths (IK)", lambda n: cable_lengths(robot, q[:n]))
    for method in METHODS:

        def call(n: int, method: str = method) -> cablecap.Tensions:
            return cablecap.tensions(robot, q[:n], qdot[:n], qddot[:n], method=method)

        found = f"{100 * call(max(sizes)).feasible.mean():5.1f} %"
        row(f"tensions({method!r})", call, found)
    wirex = f"{WIREX_US[0]}-{WIREX_US[1]}"
    print(f"  {'WireX C++ (reference, not run)':<34}{wirex:>13}")
    print(f"  {'scipy linprog per pose':<34}{base:>13.1f}   (on {min(sample, len(q))} poses)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 100_000])
    parser.add_argument("--repeat", type=int, default=3, help="timings per cell (best kept)")
    parser.add_argument("--sample", type=int, default=200, help="poses for linprog")
    args = parser.parse_args()
    print(
        f"{platform.machine()}, {os.cpu_count()} CPUs, load average "
        f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}; Python "
        f"{platform.python_version()}, jax {jax.__version__}, numpy {np.__version__}, "
        f"cablecap {cablecap.__version__}"
    )
    for robot in (ipanema_like(), cogiro_like()):
        bench(robot, args.sizes, args.repeat, args.sample)
    print(f"\nload average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
