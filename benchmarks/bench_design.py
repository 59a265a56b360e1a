"""Design by gradients on the paper's spatial robot (issue 12's acceptance, too slow for CI).

Attachments (platform and base) vary within +-0.1 m boxes; the objective is the worst-case
SEACM over the 11^3 grid of [0.3, 0.7]^3 m at zero rotation. The optimised model is saved
as TOML, loaded back, and its worst case recomputed by the engine's own SEACM kernel
(:func:`cablecap.seacm`) on that grid and on a held-out 21^3 grid of the same region.

Prints the figures and times, and the gradient cost against finite differences measured in
the same run (one surrogate gradient vs the 2n objective evaluations of central
differences).

    python benchmarks/bench_design.py [--iterations 30] [--out bench-design]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import cablecap
from cablecap import design as dsn


def grid(robot: cablecap.Robot, step: float) -> cablecap.Grid:
    axes = {name: (0.3, 0.7 + 1e-12, step) for name in ("x", "y", "z")}
    return cablecap.make_grid(robot, axes, {"a": 0.0, "b": 0.0, "c": 0.0})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--out", type=Path, default=Path("bench-design"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    robot = cablecap.robots.paper_spatial()
    train, held_out = grid(robot, 0.04), grid(robot, 0.02)
    assert train.size == 11**3 and held_out.size == 21**3
    d = dsn.design(robot, {"platform-attachments": 0.1, "base-attachments": 0.1})
    obj = dsn.objective(d, train, "worst-seacm")

    t0 = time.perf_counter()
    obj.surrogate(d.x0, 1.0)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(3):
        obj.surrogate(d.x0, 1.0)
    grad_s = (time.perf_counter() - t0) / 3
    obj.seacm(d.x0)
    t0 = time.perf_counter()
    obj.seacm(d.x0)
    value_s = time.perf_counter() - t0
    print(f"design: {d.size} parameters, {train.size} poses, compile {compile_s:.1f} s")
    print(
        f"surrogate + gradient {grad_s * 1e3:.0f} ms; one exact objective {value_s * 1e3:.0f} ms; "
        f"central differences would take {2 * d.size} of those = {2 * d.size * value_s:.1f} s "
        f"({2 * d.size * value_s / grad_s:.0f}x the gradient)"
    )

    t0 = time.perf_counter()
    result = dsn.optimize(obj, max_iter=args.iterations)
    opt_s = time.perf_counter() - t0
    path = cablecap.save(result.robot, args.out / "spatial-optimized.toml")
    saved = cablecap.load(path)
    rows = []
    for name, g in (("11^3 (optimised on)", train), ("21^3 (held out)", held_out)):
        before = float(np.min(cablecap.seacm(robot, g.points())))
        after = float(np.min(cablecap.seacm(saved, g.points())))
        rows.append((name, before, after))
    print(
        f"optimisation: {len(result.history)} evaluations, {opt_s:.1f} s, temperatures "
        f"{', '.join(f'{t:.3g}' for t in result.temperatures)}; {result.message}"
    )
    print("| grid | worst-case SEACM, paper robot | optimised (from the saved TOML) | gain |")
    print("|---|---|---|---|")
    for name, before, after in rows:
        print(f"| {name} | {before:.4f} m/s^2 | {after:.4f} m/s^2 | {after - before:+.4f} |")
    shift = np.abs(result.x - d.x0).reshape(-1, 3)
    print(f"largest attachment move {shift.max():.4f} m (box 0.1 m); model: {path}")
    ok = all(after > before for _, before, after in rows)
    print("acceptance (gain on both grids, recomputed from the saved model):", ok)


if __name__ == "__main__":
    main()
