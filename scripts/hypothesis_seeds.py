"""Run the property tests (every ``@given`` test) under many hypothesis seeds.

CI runs them derandomized (one fixed set of examples); this script is the check that they
pass for other draws too (issue 13: 20 seeds, 0 failures). Each seed is one pytest run in
the ``dev`` profile (``CI`` unset), where ``--hypothesis-seed`` picks the examples.

    python scripts/hypothesis_seeds.py [--seeds 20] [--first 0]
"""

from __future__ import annotations

import argparse
import ast
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def property_tests() -> list[str]:
    """Node ids of the tests decorated with hypothesis's ``@given``."""
    ids = []
    for path in sorted((ROOT / "tests").glob("test_*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and any(
                isinstance(d, ast.Call) and getattr(d.func, "id", "") == "given"
                for d in node.decorator_list
            ):
                ids.append(f"tests/{path.name}::{node.name}")
    return ids


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=0)
    opts = parser.parse_args()
    tests = property_tests()
    print(f"{len(tests)} property tests: {', '.join(t.split('::')[1] for t in tests)}")
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    failed = []
    for seed in range(opts.first, opts.first + opts.seeds):
        t = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             f"--hypothesis-seed={seed}", *tests],
            cwd=ROOT, env=env, capture_output=True, text=True,
        )  # fmt: skip
        status = "pass" if proc.returncode == 0 else "FAIL"
        print(f"seed {seed:3d}: {status} ({time.perf_counter() - t:.0f} s)", flush=True)
        if proc.returncode != 0:
            failed.append(seed)
            print(proc.stdout[-3000:])
    print(f"{opts.seeds} seeds, {len(failed)} failed" + (f": {failed}" if failed else ""))
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
