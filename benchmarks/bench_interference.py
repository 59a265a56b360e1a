"""Clearance throughput: every pair of an 8-cable spatial robot with a box platform and a
box obstacle, on 10^5 poses.

The robot is the paper's spatial robot (7 cables) with an 8th cable, 4 mm cables, a box
of the platform's size (0.3 x 0.2 x 0.1 m) on it and a 0.2 m box obstacle on the floor:
28 cable-cable pairs, 8 cable-platform pairs (attached), 8 cable-obstacle pairs and the
box-box pair, 45 in all. Prints the machine, the wall and CPU time per pose of
:func:`cablecap.clearances` (after an untimed pass over the same poses that compiles
every program), the same for the cable-cable pairs alone (the robot without shapes and
obstacles: WireX's cable-cable test takes 8-16 us per pose), the ratio to the target
(< 1 us per pose) and the load average.

    python benchmarks/bench_interference.py [--poses 100000]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import numpy as np

import cablecap
from cablecap import Attachment, Box, Cable, robots

TARGET_US = 1.0


def robot(shapes: bool) -> cablecap.Robot:
    base = robots.paper_spatial()
    eighth = Cable(
        "cable 8",
        (Attachment(0, (1.0, 0.0, 0.0)), Attachment(1, (0.15, -0.10, -0.05))),
        0.0,
        1000.0,
    )
    cables = tuple(dataclasses.replace(c, diameter=0.004) for c in (*base.cables, eighth))
    if not shapes:
        return dataclasses.replace(base, cables=cables)
    link = dataclasses.replace(base.links[0], shapes=(Box((0.0, 0.0, 0.0), (0.3, 0.2, 0.1)),))
    obstacle = Box((0.5, 0.5, 0.1), (0.2, 0.2, 0.2))
    return dataclasses.replace(base, links=(link,), cables=cables, obstacles=(obstacle,))


def poses(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    xyz = rng.uniform((0.2, 0.2, 0.3), (0.8, 0.8, 0.8), (n, 3))
    abc = rng.uniform(-0.3, 0.3, (n, 3))
    return np.concatenate([xyz, abc], axis=1)


def bench(r: cablecap.Robot, q: np.ndarray, label: str) -> float:
    cablecap.clearances(r, q)  # compile outside the timing
    t, c = time.perf_counter(), time.process_time()
    got = cablecap.clearances(r, q)
    dt, cpu = time.perf_counter() - t, time.process_time() - c
    us = 1e6 * dt / q.shape[0]
    hit = float(np.mean(got.clearance < 0))
    print(
        f"{label:34s} {len(got.pairs):3d} pairs {q.shape[0]:>8d} poses  {dt:6.2f} s  "
        f"{us:6.2f} us/pose (CPU {1e6 * cpu / q.shape[0]:6.2f} us/pose, "
        f"{1e9 * dt / q.shape[0] / len(got.pairs):5.1f} ns/pair)  interfering {100 * hit:5.1f} % "
        f"| load {os.getloadavg()[0]:.1f}"
    )
    return us


def cpu_model() -> str:
    """The CPU's model name (Linux), else empty."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((ln.split(":", 1)[1].strip() for ln in f if "model name" in ln), "")
    except OSError:
        return ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=100_000)
    args = ap.parse_args()
    print(
        f"machine: {platform.machine()} {platform.processor() or cpu_model()}, "
        f"{os.cpu_count()} cores, python {platform.python_version()}, "
        f"jax {__import__('jax').__version__}"
    )
    q = poses(args.poses)
    full = bench(robot(True), q, "8 cables + box platform + obstacle")
    cables = bench(robot(False), q, "8 cables, cable-cable pairs only")
    print()
    print(f"cable-cable vs WireX (8-16 us/pose): {8 / cables:.0f}-{16 / cables:.0f}x faster")
    verdict = "PASS" if full < TARGET_US else "MISS"
    print(f"target (issue 24): every pair {full:.2f} us/pose < {TARGET_US} us/pose: {verdict}")


if __name__ == "__main__":
    main()
