"""SEACM throughput on the paper's grids vs the 2^m-corner + ConvexHull method.

Prints poses/s of cablecap's batched SEACM on the planar robot's 1 deg grid and the spatial
robot's translation grid at zero rotation (101^3 at the paper's 0.01 m), and the per-pose
time of the brute-force method (all 2^m corners of A_a, scipy ConvexHull, min facet
distance) on a sample of the same poses, measured in the same run, with the ratio.

    python benchmarks/bench_seacm.py [--step 0.01] [--sample 40] [--all]

``--all`` also times SEACM, WCW and kappa together, in the same run (that ratio is against
SEACM by the hull method alone, so it understates the advantage). The last lines check the
spatial ratios against issue 14's targets (>= 10,000x SEACM, >= 5,000x all three); the
planar figures are printed, not checked (the hull method is cheap on a 2-D set). Each row
also gives the ratio of CPU times (steadier than wall time on a shared machine) and the
load average.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

import cablecap
from cablecap import robots

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracles import hull_signed_distance  # noqa: E402


def grid_poses(robot: cablecap.Robot, step: float) -> np.ndarray:
    if robot.name == "paper-planar":
        g = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
    else:
        g = cablecap.make_grid(
            robot,
            {"x": (0, 1, step), "y": (0, 1, step), "z": (0, 1, step)},
            fixed={"a": 0.0, "b": 0.0, "c": 0.0},
        )
    return g.points().reshape(-1, robot.dof)


def hull_seacm(robot: cablecap.Robot, q: np.ndarray) -> float:
    """The brute-force SEACM of one pose: dynamics, 2^m corners, ConvexHull, facet distance."""
    d = cablecap.dynamics(robot, q)
    m_inv = np.linalg.inv(d.M)
    gens, centre = -m_inv @ d.L.T, -m_inv @ d.G
    return float(
        hull_signed_distance(gens, robot.f_min, robot.f_max, centre, np.zeros((1, robot.dof)))[0]
    )


#: Issue 14's targets for the spatial robot: the ratio to the hull method, by metric set.
TARGETS = {("seacm",): 10_000, ("seacm", "wcw", "kappa"): 5_000}


def bench(robot: cablecap.Robot, q: np.ndarray, sample: int, names: tuple[str, ...]) -> float:
    """Time ``names`` on the poses ``q`` and the hull method on a sample; print one row and
    return the ratio."""
    # Compile outside the timing: one untimed pass over the same poses compiles every program
    # the timed pass runs, the general kernel of the few sets the fast one does not trust
    # included (a separate jit, compiled on its first untrusted set: 7 sets of the spatial
    # 0.01 m grid, whose first compilation was 6.8 s of a timed pass on a loaded machine).
    cablecap.evaluate(robot, q, names)
    t, c = time.perf_counter(), time.process_time()
    fast = cablecap.evaluate(robot, q, names)["seacm"]
    dt, cpu = time.perf_counter() - t, time.process_time() - c
    rate = q.shape[0] / dt
    rng = np.random.default_rng(0)
    ok = np.flatnonzero(np.isfinite(fast))
    pick = rng.choice(ok, size=min(sample, ok.size), replace=False)
    hull_seacm(robot, q[pick[0]])  # warm the single-pose path
    t, c = time.perf_counter(), time.process_time()
    ref = np.array([hull_seacm(robot, q[i]) for i in pick])
    per_hull = (time.perf_counter() - t) / pick.size
    cpu_hull = (time.process_time() - c) / pick.size
    err = np.max(np.abs(ref - fast[pick]) / np.maximum(1.0, np.abs(ref)))
    print(
        f"{robot.name:14s} {'+'.join(names):16s} {q.shape[0]:>9d} poses  {dt:7.2f} s  "
        f"{rate:10.0f} poses/s  "
        f"({1e6 / rate:6.2f} us/pose) | hull {1e3 * per_hull:7.2f} ms/pose on {pick.size} "
        f"poses | ratio {per_hull * rate:8.0f}x (CPU time {cpu_hull * q.shape[0] / cpu:6.0f}x) "
        f"| max rel diff {err:.1e} | load {os.getloadavg()[0]:.1f}"
    )
    return per_hull * rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=0.01, help="spatial grid step, m")
    ap.add_argument("--sample", type=int, default=40, help="poses timed with ConvexHull")
    ap.add_argument("--all", action="store_true", help="also time SEACM + WCW + kappa together")
    args = ap.parse_args()
    runs = [("seacm",), ("seacm", "wcw", "kappa")] if args.all else [("seacm",)]
    print(
        f"machine: {platform.machine()} {platform.processor() or ''}, "
        f"{os.cpu_count()} cores, python {platform.python_version()}, "
        f"jax {__import__('jax').__version__}"
    )
    planar, spatial = robots.paper_planar(), robots.paper_spatial()
    ratios = {}
    for robot, step in ((planar, np.deg2rad(1.0)), (spatial, args.step)):
        q = grid_poses(robot, step)
        for names in runs:
            ratios[robot.name, names] = bench(robot, q, args.sample, names)
    print()
    for names in runs:
        got, want = ratios["paper-spatial", names], TARGETS[names]
        verdict = "PASS" if got >= want else "FAIL"
        label = "+".join(names)
        print(f"acceptance (issue 14): spatial {label} {got:,.0f}x >= {want:,}x: {verdict}")


if __name__ == "__main__":
    main()
