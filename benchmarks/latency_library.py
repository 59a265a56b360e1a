"""Library latency: a robot compiles once, then every process and batch size reuses it.

Each figure is the wall time of a fresh Python process's steps (what a user waits for),
with cablecap's program cache in a scratch folder:

- *warm*: a process after one that computed the spatial robot (the cache filled):
  ``import cablecap``, then the first ``seacm`` on 7 poses, then the same on a copy of the
  robot with every base anchor moved 1 cm, then batches of 1, 7, 100, 2,197 and 10^5 poses,
  with the number of programs compiled (XLA) and loaded (disk) in each step;
- *cold*: an empty cache, the first call of every metric on 7 poses of the spatial robot
  and of a CASPR robot (BioBiped by default), with, per program compiled, its tracing,
  lowering and XLA compilation (wall and CPU seconds) and its executable's size.

Run by ``bench_latency.py``; alone: ``python benchmarks/latency_library.py [--caspr PATH]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]

#: What the child processes run: steps timed from process start, as JSON on stdout.
_CHILD = textwrap.dedent(
    """
    import time
    start = time.perf_counter()
    import dataclasses, json, sys, warnings
    import numpy as np
    import cablecap
    from cablecap import _programs, robots
    steps = {"import": time.perf_counter() - start}

    def step(name, fn):
        before = dict(_programs.COUNTS)
        t, c = time.perf_counter(), time.process_time()
        fn()
        steps[name] = {
            "s": time.perf_counter() - t,
            "cpu": time.process_time() - c,
            **{k: _programs.COUNTS[k] - before[k] for k in ("compiled", "loaded")},
        }

    def moved(robot, by):
        cables = []
        for cable in robot.cables:
            points = tuple(
                dataclasses.replace(a, location=(a.location[0] + by, *a.location[1:]))
                if a.link == 0 else a
                for a in cable.attachments
            )
            cables.append(dataclasses.replace(cable, attachments=points))
        return dataclasses.replace(robot, cables=tuple(cables))

    def poses(n):
        rng = np.random.default_rng(1)
        return np.concatenate([rng.uniform(0.3, 0.7, (n, 3)), rng.uniform(-0.2, 0.2, (n, 3))], 1)

    mode, model = sys.argv[1], sys.argv[2]
    programs = []
    if mode == "cold":
        # Per program compiled: tracing, lowering and XLA's compilation (wall and CPU
        # seconds) and the serialized executable's size, the steps Program takes in one call.
        import pickle
        from jax.experimental import serialize_executable

        def timed(self, key, values, arrays):
            marks = [(time.perf_counter(), time.process_time())]
            traced = self._jitted.trace(values, *arrays)
            marks.append((time.perf_counter(), time.process_time()))
            lowered = traced.lower()
            marks.append((time.perf_counter(), time.process_time()))
            options = getattr(self, "options", lambda key: {})(key)  # older trees: none
            executable = lowered.compile(compiler_options=options)
            marks.append((time.perf_counter(), time.process_time()))
            _programs._count("compiled")
            blob = pickle.dumps(serialize_executable.serialize(executable))
            row = {"kernel": self._name[1], "static": self._name[2], "shape": key[0][1][0]}
            for i, part in enumerate(("trace", "lower", "compile")):
                row[part] = marks[i + 1][0] - marks[i][0]
                row[part + "_cpu"] = marks[i + 1][1] - marks[i][1]
            row["MB"] = len(blob) / 1e6
            programs.append(row)
            return executable

        _programs.Program._load_or_compile = timed
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot = robots.BUILTIN[model]() if model in robots.BUILTIN else cablecap.load(model)
        q = np.zeros((7, robot.dof))
        if model == "paper-spatial":
            q = poses(7)
        step("every metric, 7 poses", lambda: cablecap.evaluate(robot, q))
    else:
        robot = robots.BUILTIN["paper-spatial"]()
        step("first seacm, 7 poses", lambda: cablecap.seacm(robot, poses(7)))
        copy = moved(robot, 0.01)
        step("first seacm, perturbed copy, 7 poses", lambda: cablecap.seacm(copy, poses(7)))
        for n in (1, 7, 100, 2197, 100_000):
            step(f"seacm, {n} poses", lambda n=n: cablecap.seacm(copy, poses(n)))
    steps["total"] = time.perf_counter() - start
    if programs:
        steps["programs"] = programs
    print(json.dumps(steps))
    """
)


def child(mode: str, model: str, cache: Path) -> dict[str, object]:
    env = {k: v for k, v in os.environ.items() if k != "CABLECAP_NO_CACHE"}
    env["CABLECAP_CACHE_DIR"] = str(cache)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, mode, model], env=env, capture_output=True, text=True
    )
    if proc.returncode != 0:
        raise SystemExit(f"child {mode} {model} failed:\n{proc.stderr}")
    out: dict[str, object] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def _line(name: str, value: object) -> str:
    if isinstance(value, dict):
        return (
            f"  {name:42s} {value['s']:7.3f} s  (CPU {value['cpu']:.3f} s; compiled "
            f"{value['compiled']}, loaded {value['loaded']})"
        )
    return f"  {name:42s} {float(value):7.3f} s"  # type: ignore[arg-type]


def _program_line(row: dict[str, Any]) -> str:
    """One program a cold call compiled: where its time went, and its executable's size."""
    times = ", ".join(
        f"{part} {row[part]:.2f} s (CPU {row[part + '_cpu']:.2f})"
        for part in ("trace", "lower", "compile")
    )
    return f"    {row['kernel']}{row['static']}, {row['shape']} poses: {times}; {row['MB']:.2f} MB"


def report(caspr: Path | None) -> list[tuple[str, bool]]:
    """Print the figures; return the acceptance checks as (description, passed)."""
    checks: list[tuple[str, bool]] = []
    with tempfile.TemporaryDirectory(prefix="cablecap-latency-lib-") as scratch:
        cache = Path(scratch) / "warm"
        print("\nlibrary, new process after one that computed the spatial robot:")
        child("warm", "paper-spatial", cache)  # fills the cache
        warm = child("warm", "paper-spatial", cache)
        for name, value in warm.items():
            print(_line(name, value))
        first, copy = warm["first seacm, 7 poses"], warm["first seacm, perturbed copy, 7 poses"]
        assert isinstance(first, dict) and isinstance(copy, dict)
        checks.append((f"warm first seacm {first['s']:.2f} s < 1 s after import", first["s"] < 1))
        checks.append((f"perturbed copy {copy['s']:.2f} s < 1 s after import", copy["s"] < 1))
        compiled = sum(v["compiled"] for v in warm.values() if isinstance(v, dict))
        checks.append((f"no compilation in the warm process ({compiled})", compiled == 0))

        print("\nlibrary, cold (empty cache), every metric on 7 poses:")
        for model, limit in (("paper-spatial", 3.0), (str(caspr) if caspr else "", 5.0)):
            if not model:
                continue
            cold = child("cold", model, Path(scratch) / f"cold-{len(checks)}")
            step = cold["every metric, 7 poses"]
            assert isinstance(step, dict)
            label = Path(model).name.removesuffix("_bodies.xml")
            print(_line(f"{label}: import", cold["import"]))
            print(_line(f"{label}: first call", step))
            for row in cold.get("programs", []):  # type: ignore[attr-defined]
                print(_program_line(row))
            checks.append((f"cold {label} {step['s']:.2f} s < {limit:.0f} s", step["s"] < limit))
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--caspr", type=Path, default=None, help="a CASPR bodies file")
    opts = parser.parse_args()
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    for text, ok in report(opts.caspr):
        print(f"  {'PASS' if ok else 'FAIL'}: {text}")


if __name__ == "__main__":
    main()
