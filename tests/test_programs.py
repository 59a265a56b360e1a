"""Robots as data: one compiled program per robot structure, at a few batch sizes, kept
on disk between processes.

A robot's numbers (anchors, masses, bounds, gravity) are a runtime input of its programs
(``cablecap._structure``), so a perturbed copy of a robot reuses the original's program. Its
results are checked against the same kernel compiled with the copy's numbers folded in as
constants (the construction before robots became data), and against the unperturbed robot
(they must differ: a program that ignored its numbers would pass the first check alone).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cablecap
from cablecap import _batch, _cache, _programs, _structure, modelfile, robots
from cablecap.model import Robot


def _moved(robot: Robot, by: float) -> Robot:
    """The robot with every base anchor (attachments on link 0) moved by ``by`` along x."""
    cables = []
    for cable in robot.cables:
        points = tuple(
            dataclasses.replace(a, location=(a.location[0] + by, *a.location[1:]))
            if a.link == 0
            else a
            for a in cable.attachments
        )
        cables.append(dataclasses.replace(cable, attachments=points))
    return dataclasses.replace(robot, cables=tuple(cables))


@dataclasses.dataclass(frozen=True)
class _Folded:
    """A structure that hands the kernel the robot itself: its numbers become trace-time
    constants, a program of its own (the way kernels were compiled before)."""

    signature: tuple[Any, ...]
    template: Robot = dataclasses.field(compare=False)
    size: int = 0
    portable: bool = False

    def robot(self, values: Any) -> Robot:
        return self.template


@pytest.fixture
def folded(monkeypatch: pytest.MonkeyPatch) -> Any:
    def split(robot: Robot) -> tuple[_Folded, np.ndarray]:
        return _Folded(("folded", id(robot)), robot), np.zeros(0)

    def use() -> None:
        monkeypatch.setattr(_batch, "split", split)

    return use


def _spatial_poses(n: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    return np.concatenate([rng.uniform(0.3, 0.7, (n, 3)), rng.uniform(-0.2, 0.2, (n, 3))], 1)


def _compiles() -> int:
    return _programs.COUNTS["compiled"] + _programs.COUNTS["loaded"]


def test_a_perturbed_copy_reuses_the_program_and_equals_a_folded_build(folded: Any) -> None:
    robot = robots.BUILTIN["paper-spatial"]()
    copy = _moved(robot, 0.01)
    q = _spatial_poses(9)
    names = ("seacm", "kappa")
    assert _structure.split(robot)[0] == _structure.split(copy)[0]
    original = cablecap.evaluate(robot, q, names)
    before, entries = _compiles(), _batch._compiled.cache_info().currsize
    shared = cablecap.evaluate(copy, q, names)
    assert _compiles() == before and _batch._compiled.cache_info().currsize == entries
    folded()
    fresh = cablecap.evaluate(copy, q, names)
    for name in names:
        np.testing.assert_allclose(shared[name], fresh[name], rtol=1e-12, atol=0)
    assert (
        np.abs(shared["seacm"] - original["seacm"]).max() > 1e-6 * np.abs(original["seacm"]).max()
    )


def test_a_robot_written_and_read_back_has_the_same_structure(tmp_path: Path) -> None:
    robot = robots.BUILTIN["paper-spatial"]()
    back = modelfile.load_toml(
        modelfile.save(dataclasses.replace(robot, name="x"), tmp_path / "r.toml")
    )
    structure, values = _structure.split(robot)
    other, numbers = _structure.split(back)
    assert structure == other
    np.testing.assert_allclose(numbers, values, rtol=1e-15)


def test_structural_zeros_are_structure_and_other_numbers_values() -> None:
    robot = robots.BUILTIN["paper-planar"]()
    heavier = dataclasses.replace(
        robot, links=tuple(dataclasses.replace(lk, mass=lk.mass * 2) for lk in robot.links)
    )
    assert _structure.split(heavier)[0] == _structure.split(robot)[0]
    assert all(lk.com[0] == 0.0 for lk in robot.links)
    lifted = dataclasses.replace(
        robot,
        links=tuple(dataclasses.replace(lk, com=(0.01, *lk.com[1:])) for lk in robot.links),
    )
    # a structural zero made non-zero: a new program (the zero was folded away)
    assert _structure.split(lifted)[0] != _structure.split(robot)[0]


def test_batches_of_one_to_three_chunks_give_identical_results(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With a chunk of 32 the ladder is (16, 32): 70 poses run as 32 + 32 + 6 (padded to
    16). Each slice evaluated alone runs at the same compiled sizes: equal bit for bit. A
    pose run at another size agrees to rounding."""
    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 32)
    robot = robots.BUILTIN["paper-spatial"]()
    q = _spatial_poses(70)
    names = ("seacm", "kappa")
    whole = cablecap.evaluate(robot, q, names)
    for stop in (32, 64):
        part = cablecap.evaluate(robot, q[:stop], names)
        for name in names:
            np.testing.assert_array_equal(part[name], whole[name][:stop])
    tail = cablecap.evaluate(robot, q[64:], names)
    single = cablecap.evaluate(robot, q[:1], names)  # 1 pose, at size 16
    for name in names:
        np.testing.assert_array_equal(tail[name], whole[name][64:])
        np.testing.assert_allclose(single[name], whole[name][:1], rtol=1e-12)
    from cablecap import metrics

    program = _batch._compiled(
        metrics._metrics_kernel, _structure.split(robot)[0], (True, True, True)
    )
    assert program.sizes() == {16, 32}


@pytest.mark.parametrize("n", [16, 256, 2048, 2197])
def test_the_ladder_has_three_sizes(n: int) -> None:
    sizes = {_batch.compiled_size(k) for k in range(1, 4097)}
    assert sizes == {16, 256, _batch.DEFAULT_CHUNK}
    assert _batch.compiled_size(n) >= min(n, _batch.DEFAULT_CHUNK)


_CHILD = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import cablecap
    from cablecap import _programs, robots
    if len(sys.argv) > 1:  # JAX's persistent cache on, in this folder
        cablecap.enable_compilation_cache(sys.argv[1])
    robot = robots.BUILTIN["paper-planar"]()
    q = np.array([[0.1, 0.2], [-0.1, 0.3]])
    value = cablecap.seacm(robot, q)
    print(json.dumps({"counts": _programs.COUNTS, "seacm": value.tolist()}))
    """
)


def _child(env: dict[str, str], *args: str) -> dict[str, Any]:
    base = {k: v for k, v in os.environ.items() if k != _cache.NO_CACHE_ENV}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, *args],
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def test_programs_are_kept_on_disk_for_the_next_process(tmp_path: Path) -> None:
    env = {_cache.CACHE_DIR_ENV: str(tmp_path)}
    first = _child(env)
    assert first["counts"]["compiled"] >= 1 and first["counts"]["stored"] >= 1
    stored = sorted((tmp_path / "programs").glob("*.bin"))
    assert stored
    second = _child(env)
    assert second["counts"]["compiled"] == 0 and second["counts"]["loaded"] >= 1
    assert second["seacm"] == first["seacm"]
    for path in stored:  # a damaged entry is a miss: compiled again, same numbers
        path.write_bytes(b"not an executable")
    third = _child(env)
    assert third["counts"]["compiled"] >= 1 and third["seacm"] == first["seacm"]


def test_an_executable_from_jax_cache_is_used_not_stored(tmp_path: Path) -> None:
    """JAX's persistent cache hands back executables that serialize without their
    functions: one it served is not written to the program folder, whose next reader would
    fail ("Function ... not found")."""
    jax_cache = str(tmp_path / "jax")
    first = _child({_cache.CACHE_DIR_ENV: str(tmp_path / "a")}, jax_cache)
    assert first["counts"]["stored"] >= 1
    other = {_cache.CACHE_DIR_ENV: str(tmp_path / "b")}
    served = _child(other, jax_cache)  # JAX's cache has it: compiled, not stored
    assert served["counts"]["stored"] == 0 and served["seacm"] == first["seacm"]
    again = _child(other, jax_cache)
    assert again["seacm"] == first["seacm"]


def test_the_program_cache_can_be_turned_off(tmp_path: Path) -> None:
    off = _child({_cache.CACHE_DIR_ENV: str(tmp_path), _cache.NO_CACHE_ENV: "1"})
    assert off["counts"]["stored"] == 0 and not (tmp_path / "programs").exists()
    restore = _cache.disable_program_cache()
    try:
        assert _cache.program_cache_dir() is None
    finally:
        restore()
    assert _cache.program_cache_dir() is not None
    assert _cache.enable_program_cache(tmp_path / "mine") == tmp_path / "mine"
    _cache.enable_program_cache()


def test_a_robot_with_a_bound_function_is_not_stored(tmp_path: Path) -> None:
    robot = robots.BUILTIN["paper-planar"]()
    with_fn = dataclasses.replace(robot, force_bounds=lambda robot, qs: (None, None))
    assert _structure.split(robot)[0].portable
    assert not _structure.split(with_fn)[0].portable
