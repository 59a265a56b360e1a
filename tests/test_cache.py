"""JAX's persistent compilation cache (cablecap._cache): on by default for the command line,
off with ``--no-cache`` or ``CABLECAP_NO_CACHE=1``, in ``CABLECAP_CACHE_DIR``; the library
turns it on only when asked (``cablecap.enable_compilation_cache``).

The command-line checks run real processes: within one process JAX's in-memory caches
would hide whether anything is written to or read from disk. Every test points the cache at
``tmp_path``; none writes to the user's cache directory.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import jax
import jax.numpy as jnp
import pytest
import typer
from jax.experimental.compilation_cache import compilation_cache
from typer.testing import CliRunner

import cablecap
import strict_json
from cablecap import _cache
from cablecap.cli import app
from cablecap.cli._app import kernels

POSE = ["pose", "paper-planar", "--q", "0,150", "--deg", "--json"]
OPTIONS = (
    "jax_compilation_cache_dir",
    "jax_persistent_cache_min_compile_time_secs",
    "jax_persistent_cache_min_entry_size_bytes",
)


def entries(folder: Path) -> set[str]:
    return {p.name for p in folder.glob("*-cache")} if folder.exists() else set()


def cablecap_process(
    args: list[str], cache: Path | None, **env: str
) -> subprocess.CompletedProcess[str]:
    base = {k: v for k, v in os.environ.items() if k not in (_cache.NO_CACHE_ENV,)}
    if cache is not None:
        base[_cache.CACHE_DIR_ENV] = str(cache)
    proc = subprocess.run(
        [sys.executable, "-m", "cablecap", *args],
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture
def jax_options() -> Iterator[None]:
    """Put JAX's cache options (and its open cache) back after a test that changes them."""
    before = {name: getattr(jax.config, name) for name in OPTIONS}
    yield
    compilation_cache.reset_cache()
    for name, value in before.items():
        jax.config.update(name, value)


def test_cli_fills_the_cache_then_reuses_it(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    cold = cablecap_process(POSE, cache)
    written = entries(cache)
    assert written, "the cold run wrote no compiled kernel"
    warm = cablecap_process(POSE, cache)
    assert warm.stdout == cold.stdout
    assert round(strict_json.loads(warm.stdout)["seacm"], 2) == 141.91
    # Every kernel came from the cache: nothing new was compiled and written.
    assert entries(cache) == written


@pytest.mark.parametrize("switch", ["--no-cache", "CABLECAP_NO_CACHE=1"])
def test_cli_off_switch_writes_nothing(tmp_path: Path, switch: str) -> None:
    cache = tmp_path / "cache"
    if switch.startswith("--"):
        proc = cablecap_process([switch, *POSE], cache)
    else:
        name, _, value = switch.partition("=")
        proc = cablecap_process(POSE, cache, **{name: value})
    assert round(strict_json.loads(proc.stdout)["seacm"], 2) == 141.91
    assert entries(cache) == set()


def test_cli_cache_dir_option_and_restored_options(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--cache-dir (in this process, through CliRunner): JAX's options are set once the
    command has checked its input (``cli._app.kernels``) and put back when it ends."""
    monkeypatch.delenv(_cache.NO_CACHE_ENV, raising=False)
    before = {name: getattr(jax.config, name) for name in OPTIONS}
    seen: dict[str, object] = {}

    @app.command("_probe", hidden=True)
    def probe(ctx: typer.Context) -> None:
        assert {name: getattr(jax.config, name) for name in OPTIONS} == before
        kernels(ctx)
        seen.update({name: getattr(jax.config, name) for name in OPTIONS})

    try:
        result = CliRunner().invoke(app, ["--cache-dir", str(tmp_path / "c"), "_probe"])
    finally:
        app.registered_commands.pop()
    assert result.exit_code == 0, result.output
    assert seen["jax_compilation_cache_dir"] == str(tmp_path / "c")
    assert seen["jax_persistent_cache_min_compile_time_secs"] == 0.0
    assert {name: getattr(jax.config, name) for name in OPTIONS} == before


def test_cli_unusable_cache_folder_warns_and_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(_cache.NO_CACHE_ENV, raising=False)
    (tmp_path / "file").write_text("")
    before = jax.config.jax_compilation_cache_dir
    result = CliRunner().invoke(app, ["--cache-dir", str(tmp_path / "file" / "x"), "robots"])
    assert result.exit_code == 0, result.output
    assert result.stderr.startswith("cablecap: warning: no compilation cache")
    assert "paper-planar" in result.stdout
    assert jax.config.jax_compilation_cache_dir == before


def test_import_changes_no_jax_option() -> None:
    code = (
        f"import jax; before = {{n: getattr(jax.config, n) for n in {OPTIONS!r}}}; "
        "import cablecap, cablecap.metrics, cablecap.cli; "
        "print({n: getattr(jax.config, n) for n in before} == before)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "True", out.stderr


def test_library_opt_in(tmp_path: Path, jax_options: None, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_cache.CACHE_DIR_ENV, str(tmp_path / "env"))
    assert _cache.default_cache_dir() == tmp_path / "env"
    folder = cablecap.enable_compilation_cache(tmp_path / "lib")
    assert folder == tmp_path / "lib"
    assert jax.config.jax_compilation_cache_dir == str(folder)
    # A program this process has never compiled (a fresh constant), however small, is kept.
    with jax.enable_x64(True):
        jax.jit(lambda x: x * 3.0 + 0.123456789)(jnp.arange(3.0)).block_until_ready()
    assert entries(folder)
    assert cablecap.enable_compilation_cache() == tmp_path / "env"


def test_default_folder_is_the_user_cache_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    import platformdirs

    monkeypatch.delenv(_cache.CACHE_DIR_ENV, raising=False)
    expected = Path(platformdirs.user_cache_dir("cablecap", appauthor=False)) / "jax"
    assert _cache.default_cache_dir() == expected
