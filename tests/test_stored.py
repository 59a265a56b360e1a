"""Kernels kept as exported programs beside the compilation cache (cablecap._stored): the
same numbers as the traced kernel, a later process loads them instead of tracing, and
what cannot be described exactly is not stored."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np

import cablecap
from cablecap import _cache, _stored, robots
from cablecap._batch import batched
from cablecap.metrics import _metrics_kernel, _stored_metrics_kernel

PLANAR = robots.paper_planar()
Q = np.deg2rad([[0.0, 150.0], [40.0, -140.0], [-90.0, 30.0]])


def test_describe_is_exact_and_refuses_what_it_cannot_write() -> None:
    text = _stored.describe(PLANAR)
    assert text is not None and "paper-planar" in text
    cable = PLANAR.cables[0]
    stronger = dataclasses.replace(cable, f_max=cable.f_max * (1 + 1e-15))
    nudged = dataclasses.replace(PLANAR, cables=(stronger, *PLANAR.cables[1:]))
    assert _stored.describe(nudged) not in (None, text)

    def bounds(q):
        return PLANAR.f_min, PLANAR.f_max

    assert _stored.describe(dataclasses.replace(PLANAR, force_bounds=bounds)) is None
    assert _stored.describe(np.zeros(3)) is None


def test_stored_kernel_matches_the_traced_one(tmp_path: Path) -> None:
    """The stored program's outputs, bit for bit those of the kernel traced as before (the
    cache on, then off)."""
    static = (True, True, True)
    with jax.enable_x64(True):
        restore = _cache.scoped_compilation_cache(tmp_path)
        try:
            got = batched(PLANAR, _stored_metrics_kernel, Q, static=static)
        finally:
            restore()
        plain = batched(PLANAR, _metrics_kernel, Q, static=static)
    assert len(list((tmp_path / _stored.FOLDER).iterdir())) == 1
    assert set(got) == set(plain)
    for name in plain:
        np.testing.assert_array_equal(got[name], plain[name], err_msg=name)


#: Evaluates the spatial robot at one pose with the compilation cache in ``argv[1]``; with
#: ``argv[2] == "loaded"``, exporting a kernel fails the run: it must come from the folder.
SCRIPT = """
import sys
import numpy as np
import cablecap
from cablecap import _cache, _stored, robots
from cablecap.metrics import evaluate
_cache.enable_compilation_cache(sys.argv[1])
if sys.argv[2] == "loaded":
    def refuse(*args):
        raise AssertionError("exported again")
    _stored._export = refuse
out = evaluate(robots.paper_spatial(), [0.5, 0.5, 0.5, 0.0, 0.0, 0.0], ("seacm", "kappa"))
print(repr(float(out["seacm"])), repr(float(out["kappa"])))
"""


def test_a_later_process_loads_the_program(tmp_path: Path) -> None:
    runs = []
    for mode in ("first", "loaded"):
        proc = subprocess.run(
            [sys.executable, "-c", SCRIPT, str(tmp_path), mode],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert proc.returncode == 0, proc.stderr
        runs.append(proc.stdout.split())
    assert runs[0] == runs[1]
    assert float(runs[0][0]) > 0  # the centre pose: in the static workspace


def test_stored_design_objective_matches_the_jitted_one(tmp_path: Path) -> None:
    """The design's objective and gradient (cablecap._stored.stored_jit): the stored
    program's numbers, bit for bit those of the jitted one (the cache on, then off)."""
    from cablecap import design

    grid = cablecap.make_grid(
        PLANAR, {"q1": (-np.pi, np.pi, np.pi / 4), "q2": (0, np.pi, np.pi / 4)}
    )
    obj = design.objective(design.design(PLANAR, {"base-attachments": 0.2}), grid)
    x = obj.design.x0 + 0.01
    restore = _cache.scoped_compilation_cache(tmp_path)
    try:
        stored_value = obj.surrogate(x, 0.5)
    finally:
        restore()
    names = {p.name.split("-")[0] for p in (tmp_path / _stored.FOLDER).iterdir()}
    assert names == {"region"}
    soft, grad, hard = obj.surrogate(x, 0.5)
    assert (stored_value[0], stored_value[2]) == (soft, hard)
    np.testing.assert_array_equal(stored_value[1], grad)
