"""Test-suite set-up: hypothesis profiles, a private compilation cache.

With the environment variable ``CI`` set (``.ci/run`` runs with ``CI=true``) hypothesis is
derandomized: every run draws the same examples, so CI cannot fail on an example no other
run will see again (a failing example is still printed with its reproduction blob). Other
runs (``dev``) draw new examples each time, as hypothesis does by default. Neither profile
has a deadline: the first example of a test compiles JAX kernels, seconds at a time.

A test's own ``@settings(...)`` overrides only what it names and inherits the rest from
the profile loaded here (conftest.py is imported before the test modules).
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    print_blob=True,
    # Derandomized runs replay no saved examples either: the same examples on any machine.
    database=None,
)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(autouse=True, scope="session")
def _private_compilation_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """One persistent compilation cache for the whole run, in a folder of the run's own.

    The CLI turns JAX's persistent compilation cache on by default, in the user's cache
    folder: the suite's CLI calls (in process and in subprocesses) use this folder instead,
    so a test run neither reads nor fills the user's cache. The library calls of the suite
    use it too, and the xdist workers share it: many test files compile the same robots'
    kernels, and each program is then compiled once per run instead of once per file and
    process. Tests of the cache set the variables themselves.
    """
    from cablecap import _cache

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the run's folder, shared by its workers
    folder = base / "jax-cache"
    folder.mkdir(exist_ok=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(_cache.CACHE_DIR_ENV, str(folder))
        restore = _cache.scoped_compilation_cache(folder)
        try:
            yield
        finally:
            restore()


@pytest.fixture
def one_pose_per_compiled_call(monkeypatch: pytest.MonkeyPatch) -> None:
    """Compile time dominates the dynamics and metrics tests (~2 s per robot, kernel and
    batch size), and the compiled batch size is min(chunk, number of poses). With a chunk
    of 1 every call, whatever its batch, reuses one compiled kernel per robot and kernel.
    Modules opt in with ``pytestmark = pytest.mark.usefixtures(...)``; tests of batching
    itself set their own chunk."""
    from cablecap import _batch

    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 1)
