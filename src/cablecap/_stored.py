"""Kernels kept on disk as exported programs, so that a warm process skips tracing them.

JAX's persistent compilation cache (:mod:`cablecap._cache`) keeps compiled executables
keyed by the lowered program, so a process still traces and lowers every kernel before it
can look its executable up: 2-3 s for the unrolled dynamics of the spatial robot, most of a
warm ``cablecap pose paper-spatial``. While that cache is on, a :func:`stored` kernel (the
metrics') or :func:`stored_jit` program (the design's objective with its gradient, its
SEACM map and cable lengths) is also kept as an exported StableHLO program
(:mod:`jax.export`) in the cache's folder ``cablecap-kernels/``, keyed by everything the
traced program depends on: the kernel, the robot (:func:`describe`: every number exact),
the static arguments, the inputs' shapes and dtypes, the platform, JAX's options that
change tracing, the versions of JAX and jaxlib and a digest of cablecap's own source. A
later process deserializes the program in milliseconds instead of tracing it, and the
compilation cache then has its executable.

Kept out: robots that are not plain numbers and names (a force-bound function, JAX arrays
of a traced design), and programs :mod:`jax.export` cannot serialize (a custom call
without a stability guarantee, or no ``flatbuffers`` package): those are traced as
before. The folder is as trusted as the compilation cache beside it (see
:mod:`cablecap._cache`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import jaxlib.version

from .model import Robot

#: The folder, inside JAX's compilation cache folder, that holds the exported kernels.
FOLDER = "cablecap-kernels"


def describe(value: object) -> str | None:
    """An exact text of a robot (or any of its parts): its dataclasses' fields, numbers by
    ``repr`` (which round-trips a float); None where a part is anything else (a function,
    an array whose text would round its numbers), which is then not stored."""
    if value is None or isinstance(value, bool | int | float | str):
        return repr(value)
    if isinstance(value, tuple | list):
        parts = [describe(v) for v in value]
        return None if None in parts else "(" + ", ".join(parts) + ")"  # type: ignore[arg-type]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = []
        for f in dataclasses.fields(value):
            text = describe(getattr(value, f.name))
            if text is None:
                return None
            fields.append(f"{f.name}={text}")
        return f"{type(value).__qualname__}({', '.join(fields)})"
    return None


@functools.cache
def _source_digest() -> str:
    """SHA-256 of cablecap's modules: a program exported by other code is never reused."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _folder() -> Path | None:
    """Where exported kernels are kept: None while the compilation cache is off."""
    cache = jax.config.jax_compilation_cache_dir
    return Path(cache) / FOLDER if cache else None


def _platform() -> str:
    """The platform the kernel runs on: the default device's (``jax.default_device``, as
    :func:`cablecap.store.device_scope` and :mod:`cablecap._batch` set it), else JAX's."""
    device = jax.config.jax_default_device
    if device is None:
        return jax.default_backend()
    return device if isinstance(device, str) else device.platform


def description(*parts: object) -> str | None:
    """The exact text of a program's closure (:func:`describe` of each part, one a line),
    or None where a part cannot be described."""
    texts = [describe(p) for p in parts]
    return None if None in texts else "\n".join(texts)  # type: ignore[arg-type]


def _key(name: str, closure: str, avals: Any) -> str:
    parts = (
        name,
        closure,
        repr([(a.shape, str(a.dtype)) for a in avals]),
        _platform(),
        f"x64={jax.config.jax_enable_x64}",
        f"precision={jax.config.jax_default_matmul_precision}",
        jax.__version__,
        jaxlib.version.__version__,
        _source_digest(),
    )
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _load(path: Path) -> Any:
    """The exported program at ``path``, or None (absent, unreadable or not a program of
    this JAX: it is exported again and replaced)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        return jax.export.deserialize(bytearray(data))
    except Exception:  # a truncated or foreign file: any error of the deserializer
        return None


def _serialized(program: Callable[..., Any], avals: Any) -> bytes | None:
    """``program`` exported for ``avals`` and serialized; None where :mod:`jax.export`
    cannot serialize it."""
    try:
        exported = jax.export.export(jax.jit(program), platforms=[_platform()])(*avals)
        return bytes(exported.serialize())
    except ImportError:  # serialization needs the flatbuffers package
        return None
    except ValueError as exc:
        # A custom call without a compatibility guarantee cannot be exported; any other
        # ValueError is the program's own, raised again where it is traced as before.
        if "custom call" in str(exc).lower():
            return None
        raise


def _save(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (concurrent processes each write a whole
    file); an unwritable folder only means the next process traces again."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError:
        return


def _exported(
    folder: Path, name: str, closure: str, program: Callable[..., Any], avals: Any
) -> Any:
    """The exported ``program`` for ``avals`` from ``folder``, exported and kept there when
    absent; None where it cannot be exported."""
    path = folder / f"{name.rsplit('.', 1)[-1]}-{_key(name, closure, avals)}"
    exported = _load(path)
    if exported is None:
        data = _serialized(program, avals)
        if data is None:
            return None
        _save(path, data)
        # The program the next process will load, called here too: both processes then
        # lower the same module, and the compilation cache serves the second.
        exported = jax.export.deserialize(bytearray(data))
    return exported


def _avals(arrays: Sequence[Any]) -> list[jax.ShapeDtypeStruct]:
    return [jax.ShapeDtypeStruct(a.shape, a.dtype) for a in arrays]


def stored[F: Callable[..., Any]](kernel: F, inputs: int = 1) -> F:
    """``kernel(robot, *arrays, *static)`` (a batch-last kernel of :mod:`cablecap._batch`,
    its first ``inputs`` arguments after the robot arrays, the rest static) that, while it
    is traced with the compilation cache on, calls its exported program from the cache's
    folder (exported and kept there the first time) instead of tracing its body."""
    name = f"{kernel.__module__}.{kernel.__qualname__}"

    @functools.wraps(kernel)
    def traced(robot: Robot, *args: Any) -> Any:
        folder = _folder()
        arrays, static = args[:inputs], tuple(args[inputs:])
        closure = description(robot, static) if folder is not None else None
        if folder is None or closure is None:
            return kernel(robot, *args)

        def program(*given: jax.Array) -> Any:
            return kernel(robot, *given, *static)

        exported = _exported(folder, name, closure, program, _avals(arrays))
        if exported is None:
            return kernel(robot, *args)
        return exported.call(*arrays)

    return traced  # type: ignore[return-value]


def stored_jit(fn: Callable[..., Any], name: str, closure: str | None) -> Callable[..., Any]:
    """``jax.jit(fn)`` for array arguments, whose program is kept in the compilation
    cache's folder while that cache is on, as :func:`stored` does: ``name`` and ``closure``
    (:func:`description` of what ``fn`` closes over; None: never stored) key it with the
    arguments' shapes and dtypes."""
    plain = jax.jit(fn)
    if closure is None:
        return plain
    # Per folder and argument shapes: the exported program, jitted (or plain, where it
    # cannot be exported); a design calls its objective tens of times.
    calls: dict[tuple[Any, ...], Callable[..., Any]] = {}

    def call(*args: Any) -> Any:
        folder = _folder()
        if folder is None:
            return plain(*args)
        avals = _avals(args)
        key = (folder, jax.config.jax_enable_x64, *((a.shape, str(a.dtype)) for a in avals))
        if key not in calls:
            exported = _exported(folder, name, closure, fn, avals)
            calls[key] = plain if exported is None else jax.jit(exported.call)
        return calls[key](*args)

    return call
