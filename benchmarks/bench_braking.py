"""Braking speeds (:func:`cablecap.braking.braking_speed`) on the paper's grids.

The planar robot's 1 degree grid (360 x 360 = 129,600 poses) x 64 directions
(:func:`cablecap.braking_directions`; its coordinates are periodic, so no bounds) and the
spatial robot's 21^3 translation grid at zero rotation x 26 directions, the cube's
neighbours in (x, y, z) with no rotation (the grid's own directions), bounds the grid's
box (the robot's joint limits on the rotations). Prints, per robot, the poses timed, seconds,
poses/s and lines (pose x direction) /s, the share of lines at speed 0, and the
extrapolated time for the whole grid where ``--poses`` takes a subset (evenly spaced
poses of the grid, so the mix of easy and hard poses is the grid's). An untimed pass on
40 poses (a full chunk of lines) compiles the programs first, or loads them from disk.

    python benchmarks/bench_braking.py [--poses 2000] [--spatial-poses 500] [--n 32]
        [--robot both|planar|spatial]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import cablecap
from cablecap import robots
from cablecap.braking import braking_directions, braking_speed


def grid(robot: cablecap.Robot) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The grid's poses ``(n, d)`` and its box."""
    if robot.name == "paper-planar":
        step = np.deg2rad(1.0)
        g = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
    else:
        g = cablecap.make_grid(
            robot,
            {"x": (0, 1, 0.05), "y": (0, 1, 0.05), "z": (0, 1, 0.05)},
            fixed={"a": 0.0, "b": 0.0, "c": 0.0},
        )
    q = g.points().reshape(-1, robot.dof)
    if robot.name == "paper-planar":
        return q, (q.min(axis=0), q.max(axis=0))
    half = np.pi / 2
    return q, (
        np.array([0.0, 0.0, 0.0, -half, -half, -half]),
        np.array([1.0, 1, 1, half, half, half]),
    )


def directions(robot: cablecap.Robot, k: int) -> np.ndarray:
    """The planar robot's K directions; the cube's 26 neighbours in the spatial robot's
    translations."""
    if robot.name == "paper-planar":
        return braking_directions(2, k)
    return np.concatenate([braking_directions(3, 26), np.zeros((26, 3))], axis=1)


def bench(robot: cablecap.Robot, k: int, poses: int | None, n_steps: int) -> None:
    q, box = grid(robot)
    dirs = directions(robot, k)
    total = q.shape[0]
    pick = q if poses is None or poses >= total else q[np.linspace(0, total - 1, poses).astype(int)]
    t = time.perf_counter()
    braking_speed(robot, pick[:40], dirs, bounds=box, n=n_steps)  # compile
    print(f"{robot.name}: untimed first pass on 40 poses {time.perf_counter() - t:.1f} s")
    t, c = time.perf_counter(), time.process_time()
    got = braking_speed(robot, pick, dirs, bounds=box, n=n_steps)
    dt, cpu = time.perf_counter() - t, time.process_time() - c
    n = pick.shape[0]
    print(
        f"{robot.name}: {n} of {total} poses x {k} directions, n={n_steps}: "
        f"{dt:.1f} s "
        f"(CPU {cpu:.1f} s), {n / dt:,.0f} poses/s, {n * k / dt:,.0f} lines/s; "
        f"speed 0 on {np.mean(got.speed == 0):.1%}; "
        f"whole grid ~{total / (n / dt):,.0f} s" + ("" if n == total else " (extrapolated)"),
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=2000, help="planar poses (0: all)")
    parser.add_argument("--spatial-poses", type=int, default=500, help="spatial poses (0: all)")
    parser.add_argument("--n", type=int, default=32, help="steps along each line")
    parser.add_argument("--robot", choices=("both", "planar", "spatial"), default="both")
    args = parser.parse_args()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}; cablecap {cablecap.__version__}"
    )
    if args.robot in ("both", "planar"):
        bench(robots.paper_planar(), 64, args.poses or None, args.n)
    if args.robot in ("both", "spatial"):
        bench(robots.paper_spatial(), 26, args.spatial_poses or None, args.n)


if __name__ == "__main__":
    main()
