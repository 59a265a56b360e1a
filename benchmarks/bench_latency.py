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
one second. Then issue 22's (item 4), each warm (its compilation cache and stored kernels
filled by a first run), each a fresh process in a scratch folder:

- ``cablecap pose paper-spatial --q 0.5,0.5,0.5,0,0,0`` against ``import cablecap``;
- a misspelled metric name (``--metrics seacn``) reported, exit code 2: < 1 s;
- the README's ``cablecap trajectory`` (planar, 301 points): < 5 s;
- ``cablecap design paper-planar --vary base-attachments=0.2`` on the 15-degree grid of
  both joints (576 poses), ``--objective sw-fraction --iterations 5`` (about 20
  evaluations, their count printed), with its report: < 10 s.

Then the library's side (:mod:`latency_library`): a warm process's first ``seacm`` on the
spatial robot and on a perturbed copy, batches of 1 to 10^5 poses with the programs
compiled and loaded counted, and cold first calls of every metric (spatial, the CASPR
robot).

    python benchmarks/bench_latency.py [--repeat 5] [--caspr BioBiped | --no-caspr]
        [--shared ../shared] [--no-issue-22]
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

import latency_library  # beside this script (benchmarks/ is on sys.path when it runs)

ROOT = Path(__file__).resolve().parents[1]
POSE = ["pose", "paper-planar", "--q", "0,150", "--deg"]


#: CPU seconds (user + system) of each process run, in order: less sensitive than wall
#: time to other work on a busy machine.
CPU: list[float] = []


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(args: list[str], env: dict[str, str], cwd: Path | None = None, code: int = 0) -> float:
    """Wall time of one fresh process (it must exit with ``code``); its CPU time goes to
    ``CPU``, its output to ``LAST``."""
    cpu = _children_cpu()
    t = time.perf_counter()
    proc = subprocess.run(args, env=env, capture_output=True, text=True, cwd=cwd)
    dt = time.perf_counter() - t
    CPU.append(_children_cpu() - cpu)
    if proc.returncode != code:
        raise SystemExit(f"{' '.join(args)} exited {proc.returncode}, not {code}:\n{proc.stderr}")
    LAST[:] = [proc.stdout, proc.stderr]
    return dt


#: Standard output and standard error of the last :func:`run`.
LAST: list[str] = ["", ""]


def median(
    args: list[str], env: dict[str, str], repeat: int, cwd: Path | None = None, code: int = 0
) -> tuple[float, list[float]]:
    times = [run(args, env, cwd, code) for _ in range(repeat)]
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


SPATIAL_POSE = ["pose", "paper-spatial", "--q", "0.5,0.5,0.5,0,0,0"]
BAD_METRIC = ["pose", "paper-planar", "--q", "0,150", "--deg", "--metrics", "seacn"]
#: The README's planar trajectory (301 grid points by default).
TRAJECTORY = [
    *("trajectory", "paper-planar", "--waypoints", "-150,120;0,0;150,-120", "--deg"),
    *("--out", "traj.nc"),
]
DESIGN = [
    *("design", "paper-planar", "--vary", "base-attachments=0.2"),
    *("--region", "q1=-180:180:15", "--region", "q2=-180:180:15", "--deg"),
    *("--objective", "sw-fraction", "--iterations", "5", "--out", "planar.toml"),
]


def verdict(label: str, t: float, limit: float) -> None:
    ok = t < limit
    print(f"  {label}: {t:.2f} s {'<' if ok else '>='} {limit:g} s: {'PASS' if ok else 'FAIL'}")


def issue_22(base: dict[str, str], scratch: Path, t_import: float, repeat: int) -> None:
    """Issue 22 item 4: warm commands against their targets (see the module docstring)."""
    env = {**base, "CABLECAP_CACHE_DIR": str(scratch / "issue22")}
    folder = scratch / "work"
    folder.mkdir()
    print("\nissue 22 (warm: a first run fills the caches; fresh processes):")
    first = run(cli(*SPATIAL_POSE), env, folder)
    show("pose paper-spatial, first run", first)
    t_pose, r_pose = median(cli(*SPATIAL_POSE), env, repeat, folder)
    show("pose paper-spatial, warm", t_pose, r_pose)
    t_bad, r_bad = median(cli(*BAD_METRIC), env, repeat, folder, code=2)
    show("pose --metrics seacn (exit code 2)", t_bad, r_bad)
    print(f"    {LAST[1].strip()}")
    show("trajectory (README), first run", run(cli(*TRAJECTORY), env, folder))
    t_traj, r_traj = median(cli(*TRAJECTORY), env, repeat, folder)
    show("trajectory (README, 301 points), warm", t_traj, r_traj)
    show("design (15-degree region), first run", run(cli(*DESIGN), env, folder))
    t_design, r_design = median(cli(*DESIGN), env, max(1, min(repeat, 3)), folder)
    show("design (15-degree region), warm", t_design, r_design)
    print(f"    {LAST[0].strip().splitlines()[-1]}")
    print(
        f"  warm pose paper-spatial - import cablecap = {t_pose - t_import:.2f} s "
        f"({t_pose / t_import:.1f}x import cablecap)"
    )
    verdict("bad metric name reported", t_bad, 1.0)
    verdict("trajectory warm", t_traj, 5.0)
    verdict("design warm", t_design, 10.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per median")
    parser.add_argument("--caspr", default="BioBiped", help="CASPR robot NAME (NAME_bodies.xml)")
    parser.add_argument("--no-caspr", action="store_true", help="skip the CASPR robot")
    parser.add_argument(
        "--shared", type=Path, default=ROOT.parent / "shared", help="folder of CASPR models"
    )
    parser.add_argument("--no-issue-22", action="store_true", help="skip issue 22's commands")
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

        if not opts.no_issue_22:
            issue_22(base, scratch, t_import, repeat)

        model = None if opts.no_caspr else find_caspr(opts.caspr, opts.shared)
        if not opts.no_issue_22:
            # the library's side (latency_library.py): warm and cold first calls, batches
            for text, passed in latency_library.report(model):
                print(f"  {'PASS' if passed else 'FAIL'}: {text}")

        if not opts.no_caspr:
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
