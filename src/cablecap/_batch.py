"""Batching: one batch-last kernel, compiled once per robot structure, run in fixed chunks.

Kernels take every per-pose input with the batch on its *last* axis (q as ``(d, B)``) and
return arrays whose last axis is the batch (see :mod:`cablecap._soa` for why). The robot's
numbers are a runtime input (:mod:`cablecap._structure`), so robots of one structure share
programs (:mod:`cablecap._programs`, which also keeps them on disk). Poses are flattened
and cut into chunks of a fixed size; a call or a last chunk with fewer poses is padded to
the next size of a short ladder (:data:`LADDER`, then the chunk), so that a kernel compiles
at three sizes at most, whatever the batch, without running 2,048 poses' worth of work for
one pose. Peak memory is set by the chunk size, not by the number of poses. Callers see
batch-first numpy arrays.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import os
import threading
from collections.abc import Callable, Hashable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from numpy.typing import ArrayLike

from ._errors import InputError
from ._programs import Program
from ._structure import Structure, split
from .model import Robot

#: Poses per compiled call; bounds peak memory independently of the grid size. Small
#: enough that a chunk's intermediate arrays stay in cache (measured fastest on CPU).
DEFAULT_CHUNK = 2048

#: Chunks in flight at once (from the main thread). XLA runs each of these programs of small
#: elementwise loops on one core, so a second chunk in flight keeps a second core busy
#: (measured 1.7x on the 2-core machine); results do not depend on it, bit for bit.
WORKERS = min(2, os.cpu_count() or 1)

#: When set, every chunk is compiled (and padded) at exactly this many poses. XLA's rounding
#: depends on the compiled batch size, so cablecap.store pins it to the size a one-call
#: evaluation of the whole grid would use: blocks then match it bit for bit.
FIXED_BATCH: contextvars.ContextVar[int | None] = contextvars.ContextVar(
    "cablecap_fixed_batch", default=None
)


#: Compiled sizes below the chunk: a call of n poses runs at the first of these (or of the
#: chunk) that holds n. Padding 1 pose to 16 costs microseconds; each size costs a compile.
LADDER = (16, 256)


def compiled_size(n: int, chunk: int | None = None) -> int:
    """Poses per compiled call for ``n`` poses (a call, or a call's last chunk): the first
    size of :data:`LADDER` that holds them, else the chunk."""
    full = chunk or DEFAULT_CHUNK
    return next((size for size in LADDER if n <= size < full), full)


@contextlib.contextmanager
def fixed_batch(size: int) -> Iterator[None]:
    """Inside the block (in this thread), compile and pad every chunk at ``size`` poses: a
    call on a few poses then reuses the program a larger call compiled at that size."""
    token = FIXED_BATCH.set(size)
    try:
        yield
    finally:
        FIXED_BATCH.reset(token)


def check_batch(
    values: ArrayLike, name: str, size: int, what: str, labels: Sequence[str] = ()
) -> np.ndarray:
    """``values`` as a float64 array of shape (..., size), or :class:`InputError` naming
    the problem: ``what`` says what the trailing axis holds, ``labels`` (one per entry)
    name the entry that is not finite."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers, got {values!r:.80}") from None
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InputError(f"{name}: trailing size must be {what}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        at = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        which = f" ({labels[at[-1]]})" if labels else ""
        raise InputError(f"{name}: not finite at index {at}{which}")
    return arr


def check_q(robot: Robot, q: ArrayLike, name: str = "q") -> np.ndarray:
    """``q`` as a float64 array of shape (..., d), or :class:`InputError` naming the problem."""
    what = f"d = {robot.dof} for robot {robot.name!r} (coordinates {', '.join(robot.coordinates)})"
    return check_batch(q, name, robot.dof, what)


@functools.lru_cache(maxsize=64)
def _compiled(
    fn: Callable[..., Any], structure: Structure, static: tuple[Hashable, ...]
) -> Program:
    """One program per (kernel, robot structure, static arguments): the robot's numbers are
    its first argument, ``values (P,)``, so robots of one structure share it."""

    def last(values: jax.Array, *arrays: jax.Array) -> Any:
        robot = structure.robot(values)
        out = fn(robot, *[jnp.moveaxis(a, 0, -1) for a in arrays], *static)
        return jax.tree.map(lambda x: jnp.moveaxis(x, -1, 0), out)

    return Program(fn, last, structure, static)


def batched(
    robot: Robot,
    fn: Callable[..., Any],
    *arrays: np.ndarray,
    static: tuple[Hashable, ...] = (),
    batch_ndim: int | None = None,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
    post: tuple[Callable[[Any], Any], ...] = (),
) -> Any:
    """Apply the batch-last kernel ``fn(robot, *per_pose_arrays, *static)`` over a batch.

    Parameters
    ----------
    arrays : per-pose inputs; the first is q ``(..., d)``, and every array shares its leading
        batch shape ``...`` (``batch_ndim`` axes, by default ``q.ndim - 1``). ``fn`` gets
        each chunk with the batch moved last (q as ``(d, B)``) and returns leaves whose last
        axis is the batch.
    static : hashable extra arguments, part of the compilation key.
    chunk : poses per compiled call (default :data:`DEFAULT_CHUNK`).
    progress : called with the number of poses finished after every chunk.
    post : batch-first functions applied in turn to each chunk's output (jitted by the
        caller, or plain Python around jitted kernels): a separate XLA program materializes
        its input, which stops XLA from fusing an expensive producer into a consumer that
        would recompute it.

    Returns
    -------
    ``fn``'s output pytree with numpy leaves of shape ``(..., *leaf shape)``.
    """
    nb = arrays[0].ndim - 1 if batch_ndim is None else batch_ndim
    batch = arrays[0].shape[:nb]
    n = int(np.prod(batch, dtype=np.int64))
    flat = [np.ascontiguousarray(a).reshape((n, *a.shape[nb:])) for a in arrays]
    fixed = FIXED_BATCH.get()
    size = fixed or compiled_size(n, chunk)
    structure, numbers = split(robot)
    kernel = functools.partial(_compiled(fn, structure, static), numbers)
    if n == 0:  # still return the right shapes and dtypes
        probe = kernel(*[jnp.ones((size, *a.shape[1:]), a.dtype) for a in flat])
        for stage in post:
            probe = stage(probe)
        return jax.tree.map(lambda x: np.zeros((*batch, *x.shape[1:]), x.dtype), probe)
    # JAX's float64 switch and default device are thread-local: carried into the workers.
    x64, device = jax.config.jax_enable_x64, jax.config.jax_default_device

    def run(start: int) -> tuple[int, Any]:
        with jax.enable_x64(x64), jax.default_device(device):
            part = [a[start : start + size] for a in flat]
            got = part[0].shape[0]
            # The last chunk runs at the ladder's size that holds it (the fixed size if set),
            # padded with copies of a valid pose so that a compiled shape is reused.
            pad = fixed or compiled_size(got, chunk)
            if got < pad:
                part = [np.concatenate([p, np.repeat(p[:1], pad - got, axis=0)]) for p in part]
            out = kernel(*[jnp.asarray(p) for p in part])
            for stage in post:
                out = stage(out)
            return got, jax.tree.map(lambda x: np.asarray(x)[:got], out)

    starts = range(0, n, size)
    pieces = []
    # Several chunks in flight from the main thread only: a caller that runs us in threads
    # of its own (dask's threaded scheduler) already keeps the cores busy.
    parallel = WORKERS > 1 and len(starts) > 1
    parallel = parallel and threading.current_thread() is threading.main_thread()
    with ThreadPoolExecutor(WORKERS) if parallel else contextlib.nullcontext() as pool:
        for got, piece in pool.map(run, starts) if pool is not None else map(run, starts):
            pieces.append(piece)
            if progress is not None:
                progress(got)
    joined = jax.tree.map(lambda *xs: np.concatenate(xs, axis=0), *pieces)
    return jax.tree.map(lambda x: x.reshape((*batch, *x.shape[1:])), joined)
