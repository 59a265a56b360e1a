"""Orientation workspaces: grids reduced over the rotation axes as they stream (issue 12).

Two parts, on the spatial paper robot, positions x, y, z = 0:1:0.05 (21^3 = 9,261), rotations
a, b, c = -10:10 deg in n values each, metrics seacm, sw, wcw:

1. Acceptance (n = 5, 1,157,625 poses): the total-orientation workspace
   (``reduce={"a": "min", "b": "min", "c": "min"}``) equals the min over the full 6-D grid
   evaluated without reduction, bit for bit (xarray's min with ``skipna=False``, all for the
   conditions); the best orientation (max) likewise, and the .zarr store's reduced run.
   Wall times of each.
2. Memory, n = 3, 5, 9 (27 to 729 rotations, up to 6.75 million poses), each run in a fresh
   process after a warm-up that compiles the kernel: peak RSS (``ru_maxrss``) and the peak
   of numpy's allocations (``tracemalloc``) of the reduced run, against the same grid
   evaluated unreduced (the baseline, measured in the same run of this script).

    python benchmarks/bench_reduce.py [--skip-acceptance]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

SETUP = r"""
import math, time
import numpy as np
import cablecap
from cablecap import robots
robot = robots.paper_spatial()
METRICS = ("seacm", "sw", "wcw")
ROT = ("a", "b", "c")

def grid(n):
    ten = math.radians(10)
    rot = {c: (-ten, ten, 2 * ten / (n - 1)) for c in ROT}
    return cablecap.make_grid(robot, {**{c: (0.0, 1.0, 0.05) for c in "xyz"}, **rot})
"""

ACCEPTANCE = (
    SETUP
    + r"""
import json
g = grid(5)
t = time.perf_counter()
full = cablecap.evaluate_grid(robot, g, METRICS)
t_full = time.perf_counter() - t
out = {"poses": g.size, "full_s": t_full}
for op in ("min", "max"):
    t = time.perf_counter()
    red = cablecap.evaluate_grid(robot, g, METRICS, reduce=dict.fromkeys(ROT, op))
    out[f"{op}_s"] = time.perf_counter() - t
    same = True
    for name, v in full.data_vars.items():
        if v.dtype == bool:
            ref = v.all(ROT) if op == "min" else v.any(ROT)
        else:
            ref = v.min(ROT, skipna=False) if op == "min" else v.max(ROT, skipna=True)
        same &= ref.values.tobytes() == red[name].values.tobytes()
    out[f"{op}_bit_identical"] = bool(same)
    out[f"{op}_sw_fraction"] = float(red.sw.mean())
# The .zarr path: blocks over x, y, z (4,096 cells each), each folding every rotation.
import tempfile
from cablecap import store
with tempfile.TemporaryDirectory() as tmp:
    t = time.perf_counter()
    zs = store.run_grid(robot, g, METRICS, tmp + "/r.zarr", reduce=dict.fromkeys(ROT, "min"))
    zs = zs.load()
    out["store_s"] = time.perf_counter() - t
    out["store_bit_identical"] = all(
        (v.all(ROT) if v.dtype == bool else v.min(ROT, skipna=False)).values.tobytes()
        == zs[name].values.tobytes()
        for name, v in full.data_vars.items()
    )
out["sw_fraction_zero_rotation"] = float(full.sw.sel(a=0, b=0, c=0, method="nearest").mean())
print(json.dumps(out))
"""
)

MEMORY = (
    SETUP
    + r"""
import json, resource, sys, tracemalloc
n, mode = int(sys.argv[1]), sys.argv[2]
reduce = dict.fromkeys(ROT, "min") if mode == "reduced" else None
# Warm-up: compile the kernel at the batch size both runs use (2,048 poses).
cablecap.evaluate_grid(robot, cablecap.make_grid(robot, {c: (0.0, 1.0, 0.05) for c in "xyz"},
                       dict.fromkeys(ROT, 0.0)), METRICS)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
tracemalloc.start()
g = grid(n)
t = time.perf_counter()
ds = cablecap.evaluate_grid(robot, g, METRICS, reduce=reduce)
if reduce is None:
    ds = ds.min(ROT, skipna=False)  # the unreduced route to the same result
dt = time.perf_counter() - t
peak = tracemalloc.get_traced_memory()[1] / 2**20
tracemalloc.stop()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"n": n, "mode": mode, "poses": g.size, "time_s": dt, "traced_peak_mib": peak,
                  "rss_before_mib": before, "peak_rss_mib": rss}))
"""
)


def _child(code: str, *args: str) -> dict[str, object]:
    out = subprocess.run(
        [sys.executable, "-c", code, *args], check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-acceptance", action="store_true", help="only the memory part")
    args = parser.parse_args()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    if not args.skip_acceptance:
        a = _child(ACCEPTANCE)
        print(
            f"\nacceptance: {a['poses']:,} poses (21^3 positions x 5^3 rotations)\n"
            f"  unreduced evaluate_grid: {a['full_s']:.2f} s\n"
            f"  reduce min: {a['min_s']:.2f} s, bit-identical to the unreduced min: "
            f"{a['min_bit_identical']}; SW fraction {a['min_sw_fraction']:.4f}\n"
            f"  reduce max: {a['max_s']:.2f} s, bit-identical to the unreduced max: "
            f"{a['max_bit_identical']}; SW fraction {a['max_sw_fraction']:.4f}\n"
            f"  reduce min into a .zarr store: {a['store_s']:.2f} s, bit-identical: "
            f"{a['store_bit_identical']}\n"
            f"  (SW fraction at zero rotation: {a['sw_fraction_zero_rotation']:.4f})"
        )
    print(
        "\nmemory (fresh process each; MiB): n per rotation axis, poses, reduced vs unreduced\n"
        f"{'n':>3} {'poses':>10} | {'reduced: s':>10} {'traced':>8} {'peak RSS':>9} | "
        f"{'unreduced: s':>12} {'traced':>8} {'peak RSS':>9} | {'RSS ratio':>9}"
    )
    for n in (3, 5, 9):
        r = _child(MEMORY, str(n), "reduced")
        f = _child(MEMORY, str(n), "full")
        print(
            f"{n:>3} {r['poses']:>10,} | {r['time_s']:>10.2f} {r['traced_peak_mib']:>8.1f} "
            f"{r['peak_rss_mib']:>9.0f} | {f['time_s']:>12.2f} {f['traced_peak_mib']:>8.1f} "
            f"{f['peak_rss_mib']:>9.0f} | {f['peak_rss_mib'] / r['peak_rss_mib']:>8.1f}x"  # type: ignore[operator]
        )
    print("(peak RSS includes the process's ~constant baseline after the warm-up compile)")


if __name__ == "__main__":
    main()
