"""Forward kinematics (cablecap.forward_kinematics) on an 8-cable, 6-DoF robot: poses per
second at 10^4 poses, beside ``scipy.optimize.least_squares`` solving one pose at a time
(as WireX and most cable-robot software do) in the same run.

The robot is bench_tensions.py's IPAnema-like one (WireX's ``IPAnema.wcrfx`` frame,
4 x 3 x 2 m, a 0.12 m platform, 8 point anchors). The poses are drawn in its workspace
(the platform's origin in a 2 x 1.4 x 1 m box, tilted up to 0.2 rad) and the lengths are
their exact cable lengths (:func:`cablecap.cable_lengths`). Two starts:

- ``tracking``: from a pose 1 cm and 0.01 rad off along every coordinate (a controller's
  previous estimate);
- ``home``: from the default start, the centre of the base anchors, level (one start for
  every pose), and with 3 more starts drawn in the default search box.

cablecap runs the whole batch in one call; the compiled program is built once (timed
separately, cablecap's on-disk program cache switched off so it is really compiled), then
each timing is the best of ``--repeat`` calls (wall time, and the process's CPU time: all
its threads' work). The baseline is scipy's
``least_squares(method="lm")`` (MINPACK's Levenberg-Marquardt) with the analytic Jacobian
of straight cables, one call per pose on the first ``--sample`` poses, from the same
starts, to the same tolerances as far as MINPACK's allow (xtol = ftol = gtol = 1e-12). The
machine may be shared: the load average is printed before and after.

    python benchmarks/bench_fk.py [--poses 10000] [--repeat 3] [--sample 300]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import numpy as np
import scipy
from bench_tensions import WORKSPACE, ipanema_like  # beside this script
from scipy.optimize import least_squares

import cablecap
from cablecap import _programs
from cablecap.model import Robot


def load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def wrapped(diff: np.ndarray) -> np.ndarray:
    """Per pose, the largest coordinate error, the angles (the last three) modulo 2 pi."""
    angles = np.abs(np.remainder(diff[:, 3:] + np.pi, 2 * np.pi) - np.pi)
    return np.maximum(np.abs(diff[:, :3]).max(1), angles.max(1))


def poses(robot: Robot, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = WORKSPACE[robot.name]
    return np.concatenate([rng.uniform(lo, hi, (n, 3)), rng.uniform(-0.2, 0.2, (n, 3))], 1)


def scipy_fk(robot: Robot, lengths: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float]:
    """One ``least_squares`` call per pose: the poses and the seconds per pose. The lengths
    and their Jacobian of straight cables from base points to platform points are written
    out in numpy (R = Rx(a) Ry(b) Rz(c), as SPATIAL_EULER_XYZ)."""
    base = np.array([c.attachments[0].location for c in robot.cables])
    plat = np.array([c.attachments[1].location for c in robot.cables])

    def rot(a: float, b: float, c: float) -> tuple[np.ndarray, list[np.ndarray]]:
        ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
        rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
        ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
        rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
        drx = np.array([[0, 0, 0], [0, -sa, -ca], [0, ca, -sa]])
        dry = np.array([[-sb, 0, cb], [0, 0, 0], [-cb, 0, -sb]])
        drz = np.array([[-sc, -cc, 0], [cc, -sc, 0], [0, 0, 0]])
        return rx @ ry @ rz, [drx @ ry @ rz, rx @ dry @ rz, rx @ ry @ drz]

    def fun(q: np.ndarray, target: np.ndarray) -> np.ndarray:
        r, _ = rot(*q[3:])
        return np.linalg.norm(q[:3] + plat @ r.T - base, axis=1) - target

    def jac(q: np.ndarray, target: np.ndarray) -> np.ndarray:
        r, dr = rot(*q[3:])
        v = q[:3] + plat @ r.T - base
        u = v / np.linalg.norm(v, axis=1, keepdims=True)
        return np.concatenate([u, *[np.sum(u * (plat @ d.T), 1)[:, None] for d in dr]], 1)

    out = np.empty_like(q0)
    t = time.perf_counter()
    for i in range(len(q0)):
        res = least_squares(
            fun,
            q0[i],
            jac,
            method="lm",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            args=(lengths[i],),
        )
        out[i] = res.x
    return out, (time.perf_counter() - t) / len(q0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--poses", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3, help="timings per case (best kept)")
    parser.add_argument("--sample", type=int, default=300, help="poses for the scipy baseline")
    args = parser.parse_args()
    cablecap.disable_program_cache()
    print(
        f"{platform.machine()} {platform.processor() or ''}, {os.cpu_count()} CPUs, "
        f"load average {load()}; Python {platform.python_version()}, jax {jax.__version__}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}, cablecap {cablecap.__version__}"
    )
    robot = ipanema_like()
    n = args.poses
    q = poses(robot, n)
    lengths = cablecap.cable_lengths(robot, q)
    off = np.array([0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    cases = {"tracking": (q + off, 1), "home": (None, 1), "home, 4 starts": (None, 4)}
    print(f"\n{robot.name}: d = {robot.dof}, m = {robot.n_cables}, {n:,} poses")
    for label, (q0, k) in cases.items():
        compiled = _programs.COUNTS["compiled"]
        t = time.perf_counter()
        fk = cablecap.forward_kinematics(robot, lengths, q0, starts=k)
        first = time.perf_counter() - t
        new = _programs.COUNTS["compiled"] - compiled
        times, cpu = [], []
        for _ in range(args.repeat):
            t, c = time.perf_counter(), time.process_time()
            fk = cablecap.forward_kinematics(robot, lengths, q0, starts=k)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        run = min(times)
        # Solved: the lengths matched (a pose of the same lengths: the true one here).
        solved = fk.residual < 1e-9
        print(
            f"  {label:<15} first call {first:5.2f} s ({new} program(s) compiled), run "
            f"{run * 1e3:7.1f} ms = {n / run:9,.0f} poses/s ({run / n * 1e6:.2f} us/pose wall, "
            f"{min(cpu) / n * 1e6:.2f} CPU); "
            f"converged {100 * fk.converged.mean():.1f} %, solved {100 * solved.mean():.1f} %, "
            f"iterations mean {fk.iterations.mean():.1f} max {fk.iterations.max()}, "
            f"max |q - q_true| where solved (angles mod 2 pi) {wrapped(fk.q - q)[solved].max():.1e}"
        )
        if k > 1:
            continue
        m = min(args.sample, n)
        begin = np.broadcast_to(
            cablecap.kinematics.search_box(robot)[0] if q0 is None else q0, q.shape
        )[:m]
        got, per_pose = scipy_fk(robot, lengths[:m], begin)
        ok = np.abs(got - q[:m]).max(1) < 1e-8
        print(
            f"  {'':<15} scipy least_squares per pose ({m} poses): {per_pose * 1e6:7.1f} "
            f"us/pose = {1 / per_pose:7,.0f} poses/s, within 1e-8 of q_true "
            f"{100 * ok.mean():.1f} %; cablecap / scipy: {per_pose / (run / n):.0f}x"
        )
    print(f"\nload average at the end {load()}")


if __name__ == "__main__":
    main()
