"""Scaling of cablecap.store.run_grid: time and peak memory vs grid size, 1 vs 2 workers.

Each measurement runs in a fresh subprocess (peak RSS from resource.getrusage), on the
planar robot's (q1, q2) grid, metrics seacm,kappa,sw,pcw,wcw (no MCS: its cost is set by
how far the neighbourhoods of Algorithm 1 grow, in cells, not by the number of poses).
Targets: time linear, memory flat.

    python benchmarks/bench_scale.py [--big] [--workers]

--big adds 10^7 poses; --workers compares 1 and 2 workers of a distributed LocalCluster
(one compute thread each, each pinned to its own core) at 10^6 poses.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

CHILD = r"""
import json, math, resource, sys, tempfile, time
import numpy as np
import cablecap
from cablecap import robots, store
n, mode = int(sys.argv[1]), sys.argv[2]
side = int(round(math.sqrt(n)))
robot = robots.BUILTIN["paper-planar"]()
step = 2 * np.pi / side
grid = cablecap.make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
metrics = ("seacm", "kappa", "sw", "pcw", "wcw")
scheduler = None
cluster = None
if mode.startswith("workers"):
    import os
    from distributed import LocalCluster
    # One compute thread per worker process (XLA would otherwise spread each worker over
    # every core, so 1 worker already uses both and 2 workers cannot double the speed).
    os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    cluster = LocalCluster(n_workers=int(mode[7:]), threads_per_worker=1, processes=True)
    scheduler = cluster.scheduler_address
    # ... and each worker on a core of its own: XLA's runtime threads still spread a worker
    # over both cores (CPU time 1.3x wall), so unpinned workers contend for the same cores
    # and 1 worker is not "one core of compute" (measured: 1.42x unpinned, 1.86x pinned).
    from distributed import Client
    with Client(scheduler) as client:
        for k, address in enumerate(sorted(client.scheduler_info()["workers"])):
            client.run(lambda k=k: os.sched_setaffinity(0, {k % os.cpu_count()}), workers=[address])
with tempfile.TemporaryDirectory() as tmp:
    store.run_grid(robot, grid, metrics, tmp + "/warm.zarr", chunk_poses=4096,
                   scheduler=scheduler)  # compile
    t = time.perf_counter()
    store.run_grid(robot, grid, metrics, tmp + "/s.zarr", scheduler=scheduler)
    dt = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"poses": grid.size, "mode": mode, "time_s": dt, "peak_rss_mib": rss}))
"""


def measure(n: int, mode: str) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), mode], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--big", action="store_true", help="also 10^7 poses")
    ap.add_argument("--workers", action="store_true", help="1 vs 2 distributed workers")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    sizes = [10**5, 10**6] + ([10**7] if args.big else [])
    print(f"{'poses':>10} {'mode':>9} {'time s':>8} {'us/pose':>8} {'peak RSS MiB':>13}")
    modes = ["threads"]
    for n in sizes:
        for mode in modes:
            r = measure(n, mode)
            us = 1e6 * r["time_s"] / r["poses"]
            print(
                f"{r['poses']:>10} {mode:>9} {r['time_s']:8.2f} {us:8.1f} {r['peak_rss_mib']:13.0f}"
            )
    if args.workers:
        times = {m: measure(10**6, m)["time_s"] for m in ("workers1", "workers2")}
        print(
            f"10^6 poses: 1 worker {times['workers1']:.2f} s, 2 workers {times['workers2']:.2f} s, "
            f"speed-up {times['workers1'] / times['workers2']:.2f}x"
        )


if __name__ == "__main__":
    main()
