"""Command-line latency: ``import cablecap`` and ``cablecap pose``, cold and warm.

Every number is the wall time of a fresh process (what a user waits for), median of
``--repeat`` runs:

- ``import cablecap``;
- ``import cablecap.cli, cablecap.metrics``: what ``cablecap pose`` has to import (JAX,
  the kernels and their SciPy imports), the floor under a warm pose;
- ``cablecap pose paper-planar --q 0,150 --deg`` cold (an empty compilation cache each
  run, so XLA compiles every kernel), with ``--no-cache``, and warm (the same cache folder
  again: the kernels are loaded from disk, not compiled);
- the first pose of a CASPR robot, cold and warm, once each (``--caspr NAME``, default
  BioBiped, found as ``NAME_bodies.xml`` under ``--shared``, default ``../shared``; or
  ``--caspr PATH`` to a bodies file; skipped when absent or with ``--no-caspr``).

Then the acceptance check of issue 14: a warm pose takes less than ``import cablecap`` plus
one second.

    python benchmarks/bench_latency.py [--repeat 5] [--caspr BioBiped | --no-caspr]
        [--shared ../shared]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
POSE = ["pose", "paper-planar", "--q", "0,150", "--deg"]


#: CPU seconds (user + system) of each process run, in order: less sensitive than wall
#: time to other work on a busy machine.
CPU: list[float] = []


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(args: list[str], env: dict[str, str]) -> float:
    """Wall time of one fresh process (it must succeed); its CPU time goes to ``CPU``."""
    cpu = _children_cpu()
    t = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t
    CPU.append(_children_cpu() - cpu)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stderr}")
    return dt


def median(args: list[str], env: dict[str, str], repeat: int) -> tuple[float, list[float]]:
    times = [run(args, env) for _ in range(repeat)]
    return statistics.median(times), times


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "cablecap", *args]


def find_caspr(name: str, shared: Path) -> Path | None:
    if Path(name).is_file():
        return Path(name)
    hits = sorted(shared.glob(f"caspr-*/**/{name}_bodies.xml")) if shared.is_dir() else []
    return hits[0] if hits else None


def show(label: str, t: float, times: list[float] | None = None) -> None:
    """One line: median wall time, median CPU time of the same runs, the runs' wall times."""
    n = len(times) if times else 1
    spread = f"  (runs: {', '.join(f'{x:.2f}' for x in times)})" if times else ""
    print(f"  {label:40s} {t:6.2f} s wall {statistics.median(CPU[-n:]):6.2f} s CPU{spread}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per median")
    parser.add_argument("--caspr", default="BioBiped", help="CASPR robot NAME (NAME_bodies.xml)")
    parser.add_argument("--no-caspr", action="store_true", help="skip the CASPR robot")
    parser.add_argument(
        "--shared", type=Path, default=ROOT.parent / "shared", help="folder of CASPR models"
    )
    opts = parser.parse_args()
    repeat = max(1, opts.repeat)

    print(
        f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.1f}; "
        f"each time: a fresh process, median of {repeat}"
    )
    base = {k: v for k, v in os.environ.items() if k != "CABLECAP_NO_CACHE"}
    scratch = Path(tempfile.mkdtemp(prefix="cablecap-bench-latency-"))
    try:
        env = {**base, "CABLECAP_CACHE_DIR": str(scratch / "unused")}
        t_import, r_import = median([sys.executable, "-c", "import cablecap"], env, repeat)
        show("import cablecap", t_import, r_import)
        t_floor, r_floor = median(
            [sys.executable, "-c", "import cablecap.cli, cablecap.metrics"], env, repeat
        )
        show("import cablecap.cli, cablecap.metrics", t_floor, r_floor)

        cold = []
        for i in range(repeat):
            cold.append(run(cli(*POSE), {**base, "CABLECAP_CACHE_DIR": str(scratch / f"c{i}")}))
        show("pose paper-planar, cold (empty cache)", statistics.median(cold), cold)
        t_off, r_off = median(cli("--no-cache", *POSE), base, repeat)
        show("pose paper-planar, --no-cache", t_off, r_off)
        warm_env = {**base, "CABLECAP_CACHE_DIR": str(scratch / "c0")}
        t_warm, r_warm = median(cli(*POSE), warm_env, repeat)
        show("pose paper-planar, warm (cache filled)", t_warm, r_warm)
        entries = list((scratch / "c0").glob("*-cache"))
        size = sum(p.stat().st_size for p in entries)
        print(f"  cache: {len(entries)} entries, {size / 1024:.0f} KiB")

        ok = t_warm < t_import + 1.0
        print(
            f"\nacceptance (issue 14): warm pose {t_warm:.2f} s "
            f"{'<' if ok else '>='} import cablecap {t_import:.2f} s + 1 s = "
            f"{t_import + 1.0:.2f} s: {'PASS' if ok else 'FAIL'}"
        )
        print(
            f"  warm pose - import cablecap = {t_warm - t_import:.2f} s; "
            f"warm pose - pose's imports = {t_warm - t_floor:.2f} s; "
            f"cold / warm = {statistics.median(cold) / t_warm:.1f}x"
        )

        if not opts.no_caspr:
            model = find_caspr(opts.caspr, opts.shared)
            if model is None:
                print(f"\n{opts.caspr}: no {opts.caspr}_bodies.xml under {opts.shared}")
                return
            sys.path.insert(0, str(ROOT / "src"))
            import cablecap

            robot = cablecap.load(model)
            args = cli("pose", str(model), "--q", ",".join(["0"] * robot.dof))
            cache = {**base, "CABLECAP_CACHE_DIR": str(scratch / "caspr")}
            print(f"\n{robot.name} (d={robot.dof}, m={robot.n_cables}), {model}:")
            show("first pose, cold (empty cache)", run(args, cache))
            show("first pose, warm", run(args, cache))
        print(f"\nload average at the end {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
