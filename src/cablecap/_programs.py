"""Compiled programs: one per (kernel, robot structure, static arguments, input shapes),
kept in memory and, across processes, on disk.

Tracing and compiling a kernel of the spatial robot takes seconds (its dynamics, sets and
eigenvalues are unrolled entry by entry, see :mod:`cablecap._soa`); running it takes
microseconds per pose. A :class:`Program` therefore compiles each input shape once per
process and keeps the executable, serialized (``jax.experimental.serialize_executable``),
in a folder of the user's cache (:func:`cablecap._cache.program_cache_dir`): a later
process loads it without tracing the kernel at all. The file's name is a hash of
everything the executable depends on: cablecap's own source files, the JAX and jaxlib
versions, the platform and device kind, the kernel's module and name, its static
arguments, the robot's :class:`~cablecap._structure.Structure` and the input shapes and
dtypes. A robot's numbers are an input, so a robot edited, converted or moved by a design
step finds its structure's program.

Only programs that mean the same in another process are stored: a structure with a
function in it (a pose-dependent bound) or a kernel defined inside a function is compiled
in every process. This cache is cablecap's own and changes no JAX option, so other code in
the process is unaffected. A loaded executable runs machine code from the file: like JAX's
own cache, keep the folder one only you can write to.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import tempfile
import threading
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

import jax
import numpy as np

from . import _cache
from ._structure import Structure

#: Counts of this process's program events (benchmarks and tests read them): ``compiled``
#: programs traced and compiled by XLA, ``loaded`` programs read from disk, ``stored``
#: programs written to disk.
COUNTS: dict[str, int] = {"compiled": 0, "loaded": 0, "stored": 0}
_COUNTS_LOCK = threading.Lock()

#: Bumped when the file layout changes (old files are then never read).
_FORMAT = 1


def _count(event: str) -> None:
    with _COUNTS_LOCK:
        COUNTS[event] += 1


@functools.cache
def _source_hash() -> str:
    """A hash of cablecap's Python sources: any edit to the package invalidates its stored
    programs (a kernel's code is read from files the key cannot otherwise see)."""
    digest = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _plain(value: object) -> bool:
    """Whether ``value``'s repr is the same in every process (numbers, strings, tuples)."""
    if isinstance(value, tuple):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (bool, int, float, str))


class Program:
    """A batch-last kernel of one robot structure, compiled per input shape.

    ``program(values, *arrays)`` runs ``fn(structure.robot(values), *arrays, *static)``
    with ``values (P,)`` the robot's numbers (:func:`cablecap._structure.split`) and the
    arrays batch-first, as :func:`cablecap._batch.batched` passes them.
    """

    def __init__(
        self,
        fn: Callable[..., Any],
        wrapped: Callable[..., Any],
        structure: Structure,
        static: tuple[Hashable, ...],
    ) -> None:
        self._jitted = jax.jit(wrapped)
        self._portable = structure.portable and _plain(static) and "<locals>" not in fn.__qualname__
        self._name = (fn.__module__, fn.__qualname__, repr(static), repr(structure.signature))
        self._executables: dict[tuple[Any, ...], Any] = {}
        self._locks: dict[tuple[Any, ...], threading.Lock] = {}
        self._lock = threading.Lock()

    def __call__(self, values: np.ndarray, *arrays: Any) -> Any:
        shapes = tuple((tuple(a.shape), str(a.dtype)) for a in (values, *arrays))
        key = (shapes, jax.config.jax_enable_x64, str(jax.config.jax_default_device))
        executable = self._executables.get(key)
        if executable is None:
            with self._lock:
                lock = self._locks.setdefault(key, threading.Lock())
            with lock:  # one thread compiles a shape; the others wait for it
                executable = self._executables.get(key)
                if executable is None:
                    executable = self._load_or_compile(key, values, arrays)
                    self._executables[key] = executable
        return executable(values, *arrays)

    def sizes(self) -> set[int]:
        """The batch sizes (leading size of the first per-pose array) compiled so far."""
        return {key[0][1][0][0] for key in self._executables}

    def _load_or_compile(self, key: tuple[Any, ...], values: np.ndarray, arrays: Any) -> Any:
        folder = _cache.program_cache_dir() if self._portable else None
        path = None if folder is None else folder / f"{self._file_key(key)}.bin"
        if path is not None and path.is_file():
            try:
                executable = _load(path)
            except Exception:  # noqa: BLE001 - an unreadable entry is a miss: compile anew
                executable = None
            if executable is not None:
                _count("loaded")
                return executable
        _watch_jax_cache()
        _served.hit = False
        executable = self._jitted.lower(values, *arrays).compile()
        _count("compiled")
        # An executable JAX's persistent cache served (a library user's opt-in, or the
        # command line's) serializes without its functions (jax 0.12: the loaded copy fails
        # with "Function ... not found"): it is used, not stored.
        if path is not None and not _served.hit and _store(path, executable):
            _count("stored")
        return executable

    def _file_key(self, key: tuple[Any, ...]) -> str:
        device = _device()
        parts = (
            _FORMAT,
            _source_hash(),
            _versions(),
            device.platform,
            device.device_kind,
            self._name,
            key[:2],
        )
        return hashlib.sha256(repr(parts).encode()).hexdigest()


#: Per thread: whether JAX's persistent cache served the compilation in progress.
_served = threading.local()


@functools.cache
def _watch_jax_cache() -> None:
    """Listen for JAX's cache hits (reported in the thread that compiles)."""

    def listen(event: str, **_: Any) -> None:
        if event == "/jax/compilation_cache/cache_hits":
            _served.hit = True

    jax.monitoring.register_event_listener(listen)


def _device() -> Any:
    """The device kernels run on: JAX's default device, else its first."""
    return jax.config.jax_default_device or jax.devices()[0]


@functools.cache
def _versions() -> tuple[str, str]:
    from importlib.metadata import version

    return jax.__version__, version("jaxlib")


def _load(path: Path) -> Any:
    from jax.experimental import serialize_executable

    with path.open("rb") as fh:
        payload, in_tree, out_tree = pickle.load(fh)
    return serialize_executable.deserialize_and_load(
        payload, in_tree, out_tree, backend=_device().platform
    )


def _store(path: Path, executable: Any) -> bool:
    """Write the executable atomically (a concurrent reader sees a whole file or none);
    False where it cannot be serialized or written, which costs only the next process's
    compilation."""
    from jax.experimental import serialize_executable

    try:
        blob = pickle.dumps(serialize_executable.serialize(executable))
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except (OSError, ValueError, TypeError, pickle.PicklingError):
        return False
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
        return False
    return True
