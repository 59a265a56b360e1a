"""Every robot / cable-set pair of CASPR model folders: does it load, and what is its SEACM?

Walks each folder given on the command line for ``NAME_bodies.xml`` files (``templates/``
left out), takes every ``<cable_set>`` of the sibling ``NAME_cables.xml``, and for each
pair, in a fresh process of its own, loads it with ``cablecap.load(BODIES, cable_set=ID)``
and computes ``cablecap.seacm_bounds`` at the file's initial pose (every joint's ``q_initial``,
:func:`cablecap.caspr.initial_pose`). One table row per pair, printed as soon as the pair
ends (so nothing runs for long without output; each process has ``--timeout`` seconds
and ``--memory-gib`` of address space): pair, d, m, facet method, SEACM, the time
of the first SEACM call (tracing + compiling + evaluating, no compilation cache) and the
process's wall time (with Python's and JAX's start-up).

A pair that is refused prints the one line of its :class:`~cablecap.LoadError` (or other
cablecap error); a pair whose process has not ended after ``--timeout`` seconds (default
60) is killed and reported as timed out, one that exhausts its ``--memory-gib`` (default
8) as out of memory; any other failure prints one line with the exception's type and
message, never a traceback. Warnings the loader gives (a cable kind
loaded as ideal cables, duplicate names made unique, a completed inertia) are listed below
the table, one line each, and the summary counts every outcome.

    python benchmarks/bench_caspr.py ../shared/caspr-models ../shared/caspr-more
        [--timeout 60] [--markdown] [--tau-max 50] [--wirex ../shared/wirex-models]

``--wirex FOLDER`` (repeatable) adds a second table: every ``*.wcrfx`` WireX file of the
folder, each in a process of its own as well, loaded with ``cablecap.load(FILE)``
(:mod:`cablecap.wirex`; ``--f-max`` for files that give no maximum cable force) and
evaluated at its home pose (:func:`cablecap.wirex.home_pose`: the centroid of the base
points, angles 0), its "load + first SEACM" column the time from the start of loading to
the end of the first SEACM call.

Hybrid robots (joints with ``actuated="true"``): CASPR files give no bounds for joint
actuators, so without ``--tau-max`` their actuators are unbounded, as in CASPR, and the
SEACM is that of the acceleration set's projection along the free directions (the "d"
column then says how many coordinates are free: the set has d - free dimensions;
:mod:`cablecap.metrics`). ``--tau-max`` bounds them (the "+ k" of the "m" column counts
the bounded actuators' generators, two per coordinate whose range holds 0).

The "method" column is how the SEACM was computed, as the work estimate chose
(:func:`cablecap.metrics.work_estimate`): exactly, by one Householder QR when
``m <= d + 1``, otherwise by a scan over all ``C(m, d - 1)`` subsets of ``d - 1``
generators (:mod:`cablecap.sets`); above :data:`cablecap.bounds.ENUMERATION_LIMIT` subsets,
by bounds (:mod:`cablecap.bounds`): the SEACM column is then the upper bound (a facet's
value found by local search) and the column gives the certified lower bound's gap.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

#: The worker's protocol: its last stdout line is this prefix and a JSON object.
RESULT = "RESULT "


# --------------------------------------------------------------------------- worker


def _one_line(text: str) -> str:
    return " ".join(text.split())


def work(
    bodies: str, cable_set: str, tau_max: float | None = None, f_max: float | None = None
) -> None:
    """Load one pair (or one WireX file, its ``cable_set`` ignored), compute its SEACM at
    the initial pose (a WireX file's home pose) and print the RESULT line. Everything that
    can go wrong becomes a field of the result, never a traceback."""
    import warnings

    import numpy as np

    import cablecap
    from cablecap.caspr import initial_pose
    from cablecap.multibody import joint_actuation
    from cablecap.wirex import home_pose

    out: dict[str, object] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            t = time.perf_counter()
            if bodies.lower().endswith(".wcrfx"):
                robot = cablecap.load(bodies, f_max=f_max)
                q = home_pose(robot)
            else:
                robot = cablecap.load(bodies, cable_set=cable_set, tau_max=tau_max)
                q = initial_pose(bodies)
            out["load_s"] = time.perf_counter() - t
            out["d"], out["m"] = robot.dof, robot.n_cables
            out["k"] = len(joint_actuation(robot))
            out["free"] = len(robot.unbounded_coordinates)
            print(
                f"loaded d={robot.dof} m={robot.n_cables} k={out['k']} free={out['free']}",
                flush=True,
            )
            t = time.perf_counter()
            found = cablecap.seacm_bounds(robot, q)
            out["seacm_s"] = time.perf_counter() - t
            out["seacm"] = float(np.asarray(found.upper))
            out["lower"] = float(np.asarray(found.lower))
        except cablecap.CablecapError as e:
            out["refused"] = _one_line(f"{type(e).__name__}: {e}")
        except Exception as e:  # the benchmark reports every failure as one line
            out["crashed"] = _one_line(f"{type(e).__name__}: {e}")
    out["warnings"] = [
        _one_line(f"{w.category.__name__}: {w.message}")
        for w in caught
        if issubclass(w.category, UserWarning)
    ]
    print(RESULT + json.dumps(out), flush=True)


# --------------------------------------------------------------------------- driver


OUTCOMES = ("computed", "refused", "timed out", "out of memory", "crashed")


@dataclass
class Row:
    pair: str
    outcome: str  # one of OUTCOMES
    d: int | None = None
    m: int | None = None
    k: int = 0  # generators of the bounded joint actuators (hybrid robots)
    free: int = 0  # coordinates with unbounded joint actuators
    seacm: float | None = None
    lower: float | None = None
    seacm_s: float | None = None
    load_s: float | None = None
    wall_s: float = 0.0
    reason: str = ""
    warnings: list[str] = field(default_factory=list)


def pairs(folder: Path) -> list[tuple[str, Path, str]]:
    """(name, bodies file, cable set id) of every pair under ``folder``, sorted."""
    import defusedxml.ElementTree as DET

    out = []
    for bodies in sorted(folder.rglob("*_bodies.xml")):
        rel = bodies.relative_to(folder)
        if "templates" in rel.parts:
            continue
        cables = bodies.with_name(bodies.name[: -len("_bodies.xml")] + "_cables.xml")
        try:
            ids = [s.get("id", "") for s in DET.parse(cables, forbid_dtd=False).getroot()]
        except (OSError, DET.ParseError) as e:
            out.append((f"{folder.name}/{rel.parent}", bodies, f"<unreadable: {e}>"))
            continue
        for sid in ids:
            out.append((f"{folder.name}/{rel.parent}[{sid}]", bodies, sid))
    return out


def method(row: Row) -> str:
    """How the pair's SEACM was computed (or would be, for a pair that did not finish)."""
    from cablecap.bounds import EXACT, estimate

    if row.d is None or row.m is None:
        return ""
    # the joint actuators' generators count as cables do; free coordinates drop out
    d, m = row.d - row.free, row.m + row.k
    if m <= d + 1:
        return "exact: QR"
    subsets = math.comb(m, d - 1)
    if estimate(d, m).method == EXACT:
        return f"exact: scan C({m},{d - 1}) = {subsets:,}"
    text = f"bounds: C({m},{d - 1}) = {subsets:.2g} subsets"
    if row.seacm is not None and row.lower is not None:
        text += f", lower {row.lower:.6g} (gap {row.seacm - row.lower:.3g})"
    return text


def _short(text: str, folder: Path) -> str:
    """Paths under ``folder`` written from the folder's name on (``caspr-more/...``)."""
    return text.replace(str(folder.resolve().parent) + os.sep, "")


#: What a process that ran out of its address space says (Python, C++, XLA; threads are
#: the first to fail under an address-space limit: their stacks are mapped up front).
_OUT_OF_MEMORY = (
    "MemoryError",
    "bad_alloc",
    "RESOURCE_EXHAUSTED",
    "Cannot allocate memory",
    "pthread_create() failed",
)


def _first_error(stderr: str) -> str:
    """The first line of ``stderr`` that says something: not a stack frame, not a banner."""
    for line in stderr.splitlines():
        text = line.strip()
        if text and not text.startswith(("@ 0x", "***", "Traceback", "File ")):
            return _one_line(text)
    return ""


def wirex_files(folder: Path) -> list[tuple[str, Path, str]]:
    """(name, file, "") of every WireX ``*.wcrfx`` file under ``folder``, sorted."""
    return [(f"{folder.name}/{f.stem}", f, "") for f in sorted(folder.rglob("*.wcrfx"))]


def run_pair(
    name: str,
    bodies: Path,
    cable_set: str,
    timeout: float,
    memory_gib: float,
    tau_max: float | None = None,
    f_max: float | None = None,
) -> Row:
    args = [sys.executable, __file__, "--one", str(bodies), cable_set]
    if tau_max is not None:
        args += ["--tau-max", str(tau_max)]
    if f_max is not None:
        args += ["--f-max", str(f_max)]
    limit = int(memory_gib * 2**30)

    def cap_memory() -> None:
        # In the child, before it starts: a pair that needs more fails alone, quickly,
        # instead of pushing a shared machine into swap.
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    t = time.perf_counter()
    try:
        proc = subprocess.run(
            args, capture_output=True, text=True, timeout=timeout, preexec_fn=cap_memory
        )
    except subprocess.TimeoutExpired as e:
        wall = time.perf_counter() - t
        stdout = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        loaded = [ln for ln in stdout.splitlines() if ln.startswith("loaded ")]
        dims = dict(kv.split("=") for kv in loaded[0].split()[1:]) if loaded else {}
        d, m = (int(dims["d"]), int(dims["m"])) if dims else (None, None)
        return Row(
            name,
            "timed out",
            d,
            m,
            k=int(dims.get("k", 0)),
            free=int(dims.get("free", 0)),
            wall_s=wall,
            reason=f"no result in {timeout:.0f} s",
        )
    wall = time.perf_counter() - t
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(RESULT)]
    if not lines:
        tail = _first_error(proc.stderr)
        oom = any(k in proc.stderr for k in _OUT_OF_MEMORY)
        return Row(
            name,
            "out of memory" if oom else "crashed",
            wall_s=wall,
            reason=f"exit {proc.returncode} (limit {memory_gib:g} GiB): {tail}"
            if oom
            else f"exit {proc.returncode}: {tail}",
        )
    res = json.loads(lines[-1][len(RESULT) :])
    row = Row(
        name,
        "computed",
        res.get("d"),
        res.get("m"),
        k=res.get("k", 0),
        free=res.get("free", 0),
        seacm=res.get("seacm"),
        lower=res.get("lower"),
        seacm_s=res.get("seacm_s"),
        load_s=res.get("load_s"),
        wall_s=wall,
        warnings=res.get("warnings", []),
    )
    if "refused" in res:
        row.outcome, row.reason = "refused", res["refused"]
    elif "crashed" in res:
        oom = any(k in res["crashed"] for k in _OUT_OF_MEMORY)
        row.outcome = "out of memory" if oom else "crashed"
        row.reason = res["crashed"]
    return row


def _cells(row: Row) -> list[str]:
    seacm = "" if row.seacm is None else f"{row.seacm:.6g}"
    first = "" if row.seacm_s is None else f"{row.seacm_s:.1f} s"
    what = seacm if row.outcome == "computed" else f"{row.outcome} (see below)"
    return [
        row.pair,
        "" if row.d is None else str(row.d) + (f" ({row.free} free)" if row.free else ""),
        "" if row.m is None else f"{row.m}" + (f" + {row.k}" if row.k else ""),
        method(row),
        what,
        first,
        f"{row.wall_s:.1f} s",
    ]


HEADER = [
    "pair",
    "d",
    "m (+ joint actuators)",
    "method",
    "SEACM at q_initial",
    "first SEACM",
    "wall",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="*", type=Path, help="CASPR model folders")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per pair")
    parser.add_argument(
        "--memory-gib", type=float, default=8.0, help="address-space limit per pair, GiB"
    )
    parser.add_argument("--markdown", action="store_true", help="print the table as markdown")
    parser.add_argument(
        "--tau-max",
        type=float,
        default=None,
        help="joint actuator bounds (+-, N m or N) for hybrid robots (default: unbounded)",
    )
    parser.add_argument(
        "--wirex", action="append", type=Path, default=[], help="a folder of WireX .wcrfx files"
    )
    parser.add_argument(
        "--f-max",
        type=float,
        default=None,
        help="maximum cable force, N, for WireX files that give none",
    )
    parser.add_argument("--one", nargs=2, metavar=("BODIES", "SET"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        work(*args.one, tau_max=args.tau_max, f_max=args.f_max)
        return
    if not args.folders and not args.wirex:
        parser.error("give one or more CASPR model folders (or --wirex FOLDER)")
    if args.folders:
        table(args, [(folder, *p) for folder in args.folders for p in pairs(folder)], HEADER)
    if args.wirex:
        if args.folders:
            print()
        todo = [(folder, *p) for folder in args.wirex for p in wirex_files(folder)]
        table(args, todo, WIREX_HEADER)


WIREX_HEADER = [
    "file",
    "d",
    "m",
    "method",
    "SEACM at home pose",
    "load + first SEACM",
    "wall",
]


def table(
    args: argparse.Namespace, todo: list[tuple[Path, str, Path, str]], header: list[str]
) -> None:
    """Run every entry of ``todo`` in its own process and print its table and summary."""
    wirex = header is WIREX_HEADER
    print(
        f"{len(todo)} {'WireX files' if wirex else 'pairs'}; {platform.machine()}, "
        f"{os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}; one process per pair, {args.timeout:.0f} s and "
        f"{args.memory_gib:g} GiB limits each",
        flush=True,
    )
    if args.markdown:
        print("| " + " | ".join(header) + " |\n|" + "---|" * len(header), flush=True)
    else:
        print("\t".join(header), flush=True)
    rows = []
    for folder, name, bodies, sid in todo:
        row = run_pair(
            name, bodies.resolve(), sid, args.timeout, args.memory_gib, args.tau_max, args.f_max
        )
        row.reason = _short(row.reason, folder)
        row.warnings = [_short(w, folder) for w in row.warnings]
        rows.append(row)
        cells = _cells(row)
        if wirex and row.seacm_s is not None and row.load_s is not None:
            cells[5] = f"{row.load_s + row.seacm_s:.1f} s"
        print("| " + " | ".join(cells) + " |" if args.markdown else "\t".join(cells), flush=True)
    noted = [r for r in rows if r.warnings]
    if noted:
        print("\nwarnings:")
        for r in noted:
            for w in r.warnings:
                print(f"  {r.pair}: {w}")
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.outcome] = counts.get(r.outcome, 0) + 1
    print(
        "\nsummary: "
        + ", ".join(f"{counts.get(k, 0)} {k}" for k in OUTCOMES)
        + f" of {len(rows)} pairs"
    )
    for kind in OUTCOMES[1:]:
        for r in rows:
            if r.outcome == kind:
                print(f"  {kind}: {r.pair}: {r.reason}")


if __name__ == "__main__":
    main()
