"""Compiled kernels kept on disk between processes: cablecap's own programs, and JAX's
persistent compilation cache.

Nearly all of a cold first call is XLA compiling the kernels. Two caches keep that work:

- **cablecap's programs** (:mod:`cablecap._programs`): every batched kernel of a robot
  structure, serialized, in ``programs`` beside JAX's folder. On by default for the library
  and the command line; off with ``CABLECAP_NO_CACHE=1``, the command line's
  ``--no-cache`` or :func:`disable_program_cache`. It changes no JAX option.
- **JAX's persistent cache**, for the other jitted functions (design gradients, facet
  queries). Its options are process-global, so the command line turns it on for the
  duration of a command (``--no-cache`` or ``CABLECAP_NO_CACHE=1`` turn it off) and the
  library never flips them on import: library users opt in with
  :func:`enable_compilation_cache`.

JAX's directory is ``CABLECAP_CACHE_DIR`` when that is set, else ``jax`` in the user's
cache directory (``platformdirs.user_cache_dir("cablecap")``, e.g. ``~/.cache/cablecap/jax``
on Linux); the programs go in ``programs`` inside ``CABLECAP_CACHE_DIR``, else beside
``jax``. Both hold machine code that is run: keep them in folders only you can write to.
Entries are keyed by the program, cablecap's sources and the JAX/XLA versions, so an edit
or an upgrade simply misses; the folders are never pruned (``rm -r`` them at will).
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


#: The program cache's folder when set by :func:`enable_program_cache` (False: turned off
#: by :func:`disable_program_cache`; None: the default, from the environment).
_programs_folder: Path | bool | None = None


def default_cache_dir() -> Path:
    """``$CABLECAP_CACHE_DIR``, else ``<user cache dir>/cablecap/jax``."""
    explicit = os.environ.get(CACHE_DIR_ENV, "").strip()
    if explicit:
        return Path(explicit).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("cablecap", appauthor=False)) / "jax"


def _switched_off() -> bool:
    return os.environ.get(NO_CACHE_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def program_cache_dir() -> Path | None:
    """Where compiled programs are kept: the folder given to :func:`enable_program_cache`,
    else ``$CABLECAP_CACHE_DIR/programs``, else ``<user cache dir>/cablecap/programs``;
    None when the cache is off (:func:`disable_program_cache`, or ``CABLECAP_NO_CACHE``
    set to 1, true, yes or on)."""
    if isinstance(_programs_folder, Path):
        return _programs_folder
    if _programs_folder is False or _switched_off():
        return None
    explicit = os.environ.get(CACHE_DIR_ENV, "").strip()
    if explicit:
        return Path(explicit).expanduser() / "programs"
    return default_cache_dir().parent / "programs"


def enable_program_cache(path: str | os.PathLike[str] | None = None) -> Path | None:
    """Keep cablecap's compiled programs on disk (the default), in ``path`` if given, else
    where :func:`program_cache_dir` says. Returns the folder in use."""
    global _programs_folder
    _programs_folder = Path(path).expanduser() if path is not None else None
    return program_cache_dir()


def disable_program_cache() -> Callable[[], None]:
    """Compile cablecap's programs in this process only: nothing read from or written to
    disk (until :func:`enable_program_cache`). Returns a function that puts the previous
    setting back (the command line's ``--no-cache`` calls it when a command ends)."""
    global _programs_folder
    previous, _programs_folder = _programs_folder, False

    def restore() -> None:
        global _programs_folder
        _programs_folder = previous

    return restore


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
