"""JAX's persistent compilation cache: compiled kernels kept on disk between processes.

Nearly all of a cold ``cablecap pose`` is XLA compiling the kernels; with the cache a later
process loads them from disk instead. The command line turns it on by default (its
``--no-cache`` option or ``CABLECAP_NO_CACHE=1`` turn it off); the library never flips
JAX's global options on import, so library users opt in with
:func:`enable_compilation_cache`.

The directory is ``CABLECAP_CACHE_DIR`` when that is set, else ``jax`` in the user's cache
directory (``platformdirs.user_cache_dir("cablecap")``, e.g. ``~/.cache/cablecap/jax`` on
Linux). JAX treats the cache as trusted code: keep it in a folder only you can write to.
Entries are keyed by the program, JAX/XLA versions and flags, so an upgrade simply misses;
the folder is never pruned (``rm -r`` it at will).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Environment variable naming the cache directory (command line and library default).
CACHE_DIR_ENV = "CABLECAP_CACHE_DIR"
#: Environment variable that, set to 1 (true, yes, on), turns the command line's cache off.
NO_CACHE_ENV = "CABLECAP_NO_CACHE"


def default_cache_dir() -> Path:
    """``$CABLECAP_CACHE_DIR``, else ``<user cache dir>/cablecap/jax``."""
    explicit = os.environ.get(CACHE_DIR_ENV, "").strip()
    if explicit:
        return Path(explicit).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("cablecap", appauthor=False)) / "jax"


def _options(path: Path) -> dict[str, Any]:
    return {
        "jax_compilation_cache_dir": str(path),
        # Our kernels compile in 0.05-1 s each and their executables are small: cache every
        # one (JAX's defaults skip compilations under 1 s).
        "jax_persistent_cache_min_compile_time_secs": 0.0,
        # -1: no size floor, and JAX does not override it for the file system.
        "jax_persistent_cache_min_entry_size_bytes": -1,
    }


def _apply(options: dict[str, Any]) -> dict[str, Any]:
    """Set JAX options, returning the previous values; restart JAX's cache on a new dir."""
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    previous = {name: getattr(jax.config, name) for name in options}
    if previous["jax_compilation_cache_dir"] != options["jax_compilation_cache_dir"]:
        # JAX opens its cache once, on the first compilation: forget the one it has open so
        # that the next compilation uses the new directory.
        compilation_cache.reset_cache()
    for name, value in options.items():
        jax.config.update(name, value)
    return previous


def enable_compilation_cache(path: str | os.PathLike[str] | None = None) -> Path:
    """Keep compiled kernels on disk so that later processes skip XLA compilation.

    Sets JAX's (process-global) persistent compilation cache options: the directory
    ``path`` (default: :func:`default_cache_dir`, i.e. ``$CABLECAP_CACHE_DIR`` or the
    user's cache directory) and thresholds low enough that cablecap's small programs are
    cached. Returns the directory. This is the library's opt-in; ``import cablecap`` never
    changes JAX's options.
    """
    target = Path(path).expanduser() if path is not None else default_cache_dir()
    _apply(_options(target))
    return target


def scoped_compilation_cache(path: str | os.PathLike[str] | None = None) -> Callable[[], None]:
    """Turn the cache on as :func:`enable_compilation_cache` does and return a function that
    puts JAX's options back (the command line calls it when a command ends, so that running
    the app inside a Python process leaves that process's JAX as it was)."""
    target = Path(path).expanduser() if path is not None else default_cache_dir()
    options = _options(target)
    previous = _apply(options)

    def restore() -> None:
        _apply(previous)

    return restore
