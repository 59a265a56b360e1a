"""Large grids: chunked, resumable, parallel evaluation into a Zarr store.

:func:`run_grid` evaluates the same Dataset as :func:`cablecap.workspace.evaluate_grid`,
but block by block into a Zarr store, so that

- peak memory is set by the block size (``chunk_poses``), not by the grid size;
- a run killed at any moment (even SIGKILL) and started again with the same arguments
  resumes: finished blocks are skipped and the store ends bit-identical to an
  uninterrupted run (a block always holds the same poses, evaluated the same way);
- blocks run in parallel: on the local threaded scheduler by default (JAX releases the GIL
  while XLA runs), or on a ``dask.distributed`` cluster (``scheduler="tcp://..."`` or a
  :class:`distributed.Client`; the store's path must be reachable from the workers).

Block layout. The grid's varying axes are cut into Zarr chunks in C order: trailing axes
are kept whole while they fit in ``chunk_poses``, the next axis is cut into pieces of
``chunk_poses // (trailing size)`` cells, and the leading axes into single cells. A block is
exactly one Zarr chunk of every variable, so no two blocks ever write the same chunk file:
concurrent and repeated writes are safe. ``chunk_poses`` defaults to ``size / 32`` clipped to
[4096, 262144] poses: it depends on the grid alone, so a resumed run finds the same layout.

Completion markers. The store is created once (a template: coordinates, attributes and
empty arrays) in a temporary directory renamed into place, so a store either exists whole
or not at all. After a block's data is written, an empty file
``STORE/.cablecap/done/<block>`` is created atomically (``os.replace``); a restart skips
the blocks with a marker and recomputes the others (a half-written chunk is overwritten).
``.cablecap`` is a Zarr group, so Zarr and xarray ignore its contents.

Settings. The attribute ``cablecap_settings`` (JSON) records the robot (its TOML text from
:func:`cablecap.modelfile.dumps`), the grid axes, the metrics, the desired sets of ``wfw``
and ``dw`` (the wrench vertices; the acceleration vertices and the speed), the block
layout, the kernel chunk, the JAX platform and cablecap's version. Running into an
existing store with other settings raises :class:`InputError` naming what differs, instead
of mixing results.

Reductions. With ``reduce`` (see :class:`cablecap.workspace.Reduction`) the store holds the
reduced grid: blocks are cut over the kept axes only (``chunk_poses`` counts kept cells),
and each block evaluates its kept cells at every combination of the reduced axes, folding
them as they stream (:func:`cablecap.workspace.evaluate_grid`'s ``reduce``), so a block's
memory does not grow with the reduced axes' samples. The settings record the reduction;
the result equals ``evaluate_grid(..., reduce=...)`` bit for bit.

MCS. Algorithm 1 is a neighbourhood filter over the grid. It is computed after all pose
blocks are stored, one tile at a time (whole blocks, :data:`MCS_TILE_POSES` poses or more;
a grid that small is one tile), from the stored ``seacm`` and ``kappa`` of the tile and a
halo around it (wrapped round periodic axes, cut at the grid's edge on the others),
:data:`cablecap.controllable_speed.HALO` cells wide at first and doubled for a tile whose poses
need more (:func:`cablecap.controllable_speed.mcs_region`): bit-identical to the whole-grid filter,
in memory set by one tile and its halo. When every tile is written the MCS is marked done (a killed
run computes it again).

Device. ``device="cpu"`` or ``"gpu"`` runs the kernels under ``jax.default_device`` of that
platform; with jax's CUDA build installed (``pip install cablecap[gpu]``) ``"gpu"`` runs the
same code on the GPU. ``None`` keeps JAX's default (the GPU when there is one; the
environment variable ``JAX_PLATFORMS=cpu`` forces the CPU). Workers of a distributed
cluster apply the same choice on their own machines.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from . import _choices, registry
from ._batch import fixed_batch
from ._errors import InputError
from ._version import __version__
from .controllable_speed import Shape, grid_axes, mcs_dataset, mcs_region
from .model import Robot
from .workspace import (
    BRAKING_DIRECTIONS,
    Axis,
    Grid,
    Reduction,
    compiled_batch,
    evaluate_grid,
    kept_grid,
    reduced_cells,
    reduction,
    reduction_attrs,
)

if TYPE_CHECKING:
    from distributed import Client

#: Dataset attribute holding the JSON settings a store was made with.
SETTINGS_ATTR = "cablecap_settings"
#: Bounds and target count of the automatic block size (poses per block).
MIN_BLOCK, MAX_BLOCK, TARGET_BLOCKS = 4096, 262_144, 32
#: Poses per tile of the MCS step (see :func:`_mcs_tiles`); a tile and its halo are in
#: memory at once. Tiles of single blocks would be slow: the halo Algorithm 1 needs (tens
#: to hundreds of cells on fine grids) is filtered again for every tile.
MCS_TILE_POSES = 1 << 20
#: Devices :func:`run_grid` accepts (JAX platforms).
DEVICES = _choices.DEVICES

_META = ".cablecap"
Progress = Callable[[int, int], None]


def auto_chunk_poses(size: int) -> int:
    """Default poses per block for a grid of ``size`` poses (a function of the grid only)."""
    return int(min(MAX_BLOCK, max(MIN_BLOCK, -(-size // TARGET_BLOCKS))))


def block_chunks(shape: Sequence[int], chunk_poses: int) -> tuple[int, ...]:
    """Zarr chunk shape (= block shape) of at most ``chunk_poses`` cells, in C order."""
    if chunk_poses < 1:
        raise InputError(f"chunk_poses must be at least 1, got {chunk_poses}")
    chunks = list(shape)
    inner = 1
    for ax in reversed(range(len(shape))):
        if inner * shape[ax] <= chunk_poses:
            inner *= shape[ax]
            continue
        chunks[ax] = max(1, chunk_poses // inner)
        for j in range(ax):
            chunks[j] = 1
        break
    return tuple(chunks)


def _block_region(shape: Sequence[int], chunks: Sequence[int], index: int) -> tuple[slice, ...]:
    counts = [-(-n // c) for n, c in zip(shape, chunks, strict=True)]
    pos = np.unravel_index(index, counts) if counts else ()
    return tuple(
        slice(int(p) * c, min(n, (int(p) + 1) * c))
        for p, c, n in zip(pos, chunks, shape, strict=True)
    )


def _n_blocks(shape: Sequence[int], chunks: Sequence[int]) -> int:
    return int(np.prod([-(-n // c) for n, c in zip(shape, chunks, strict=True)], dtype=np.int64))


def _subgrid(grid: Grid, region: Sequence[slice]) -> Grid:
    """The grid restricted to ``region`` on its varying axes (fixed axes kept)."""
    it = iter(region)
    axes = []
    for a in grid.axes:
        if a.fixed:
            axes.append(a)
        else:
            s = next(it)
            axes.append(Axis(a.name, a.values[s], a.periodic, a.step))
    return Grid(tuple(axes))


@contextlib.contextmanager
def device_scope(device: str | None) -> Iterator[None]:
    """Run JAX computations on ``device`` ("cpu", "gpu") or JAX's default (``None``)."""
    if device is None:
        yield
        return
    import jax

    if device not in DEVICES:
        raise InputError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    try:
        dev = jax.devices(device)[0]
    except RuntimeError as exc:
        hint = " (install jax's CUDA build: pip install 'cablecap[gpu]')" if device == "gpu" else ""
        raise InputError(f"device {device!r} is not available to JAX{hint}: {exc}") from None
    with jax.default_device(dev):
        yield


class _Job:
    """What every block needs; a plain class so that dask does not traverse it."""

    def __init__(
        self,
        path: str,
        robot: Robot,
        grid: Grid,
        metrics: tuple[str, ...],
        chunks: tuple[int, ...],
        chunk: int | None,
        device: str | None,
        reduce: Reduction | None,
        sets: dict[str, Any],
    ) -> None:
        self.path, self.robot, self.grid, self.metrics = path, robot, grid, metrics
        self.chunks, self.chunk, self.device, self.reduce = chunks, chunk, device, reduce
        self.sets = sets  # evaluate_grid's desired sets (wfw, dw)
        # The batch size evaluate_grid compiles for the whole grid, reduced axes included.
        self.batch = compiled_batch(grid, chunk)
        self.shape = grid.shape if reduce is None else kept_grid(grid, reduce).shape
        self.whole = () if reduce is None else reduce.axes


def _marker(path: str, name: str) -> Path:
    return Path(path) / _META / "done" / name


def _mark(path: str, name: str) -> None:
    final = _marker(path, name)
    tmp = final.with_name(f".{name}.{uuid.uuid4().hex}")
    tmp.write_bytes(b"")
    os.replace(tmp, final)


def _shape(name: str) -> Shape:
    """Algorithm 1's neighbourhood of a grid metric."""
    shape = registry.METRICS[name].neighbourhood
    assert shape is not None, name  # only grid metrics reach here
    return shape


def _run_block(job: _Job, index: int) -> int:
    """Evaluate block ``index``, write it into the store, then mark it done."""
    if _marker(job.path, str(index)).exists():
        return index
    region = _block_region(job.shape, job.chunks, index)
    # XLA's rounding depends on the compiled batch size: compile every chunk at the size a
    # one-call evaluate_grid of the whole grid uses, so every pose sees the same program.
    with fixed_batch(job.batch), device_scope(job.device):
        if job.reduce is None:
            ds = evaluate_grid(
                job.robot, _subgrid(job.grid, region), job.metrics, chunk=job.batch, **job.sets
            )
        else:
            ds = _reduced_block(job, region)
    dims = [d for d in job.grid.dims if d not in job.whole]
    _write_region(ds, job.path, dict(zip(dims, region, strict=True)))
    _mark(job.path, str(index))
    return index


def _reduced_block(job: _Job, region: Sequence[slice]) -> xr.Dataset:
    """A block of a reduced grid: a C-order run of kept cells (as :func:`block_chunks` cuts
    them), evaluated where the whole-grid run puts them (:func:`reduced_cells`)."""
    assert job.reduce is not None
    sizes = [s.stop - s.start for s in region]
    first = int(np.ravel_multi_index([s.start for s in region], job.shape)) if region else 0
    cells = range(first, first + int(np.prod(sizes, dtype=np.int64)))
    out = reduced_cells(
        job.robot, job.grid, job.reduce, job.metrics, cells, chunk=job.batch, **job.sets
    )
    dims = [d for d in job.grid.dims if d not in job.whole]
    return xr.Dataset({name: (dims, v.reshape(sizes)) for name, v in out.items()})


def _write_region(ds: xr.Dataset, path: str, region: dict[str, slice]) -> None:
    ds = ds.drop_vars(list(ds.coords))
    ds.attrs = {}
    for v in ds.data_vars.values():
        v.attrs = {}
    ds.to_zarr(path, region=region, consolidated=False)


def _settings(
    robot: Robot,
    grid: Grid,
    metrics: Sequence[str],
    chunks: tuple[int, ...],
    chunk: int | None,
    device: str | None,
    reduce: Reduction | None,
    sets: Mapping[str, Any],
) -> dict[str, Any]:
    import jax

    from .modelfile import dumps

    return {
        "robot": dumps(robot),
        "grid": [
            {"name": a.name, "values": list(a.values), "periodic": a.periodic, "step": a.step}
            for a in grid.axes
        ],
        "metrics": list(metrics),
        # Vertices and speed as numbers (nested lists): equal settings give equal JSON.
        # Absent without wfw and dw, as in the stores made before they were supported.
        **(
            {
                "desired": {
                    key: None if value is None else np.asarray(value, dtype=float).tolist()
                    for key, value in sets.items()
                }
            }
            if sets
            else {}
        ),
        "chunks": list(chunks),
        "chunk": chunk,
        "device": device or jax.default_backend(),
        "version": __version__,
        "reduce": None if reduce is None else {"axes": list(reduce.axes), "op": reduce.op},
    }


def _inputs(metrics: Sequence[str]) -> tuple[str, ...]:
    """What a block evaluates for ``metrics``: the pose metrics (those the grid metrics are
    computed from among them), the conditions on desired sets (``wfw``, ``dw``) and the
    braking speed."""
    own = ("desired", "clearance", "braking")
    desired = (n for n in metrics if registry.METRICS[n].scope in own)
    return (*registry.pose_inputs(metrics), *desired)


def _template(
    robot: Robot,
    grid: Grid,
    metrics: Sequence[str],
    chunks: tuple[int, ...],
    reduce: Reduction | None,
    sets: Mapping[str, Any],
) -> xr.Dataset:
    """Empty (dask) arrays with the names, dtypes, attributes and coordinates of the
    result, from a one-pose evaluation (one pose of the reduced axes too)."""
    import dask.array as da

    one = _subgrid(grid, [slice(0, 1)] * len(grid.shape))
    probe = evaluate_grid(robot, one, _inputs(metrics), reduce=reduce, **sets)
    dims, shape = grid.dims, grid.shape
    if reduce is not None:  # the probe's reduce_<axis> values are its one pose's
        probe.attrs.update(reduction_attrs(robot, grid, reduce))
        dims, shape = kept_grid(grid, reduce).dims, kept_grid(grid, reduce).shape
    for name in metrics:
        if registry.METRICS[name].scope == "grid":
            # One step is enough for the labels: on one pose Algorithm 1 never converges
            # (the neighbourhood cannot grow), and the ball would run all max_steps.
            probe[name] = mcs_dataset(probe, _shape(name), max_steps=1)
    coords: dict[str, Any] = {}  # xarray Variables
    for a in grid.axes:
        if reduce is not None and a.name in reduce.axes:
            continue
        var = probe[a.name].variable
        coords[a.name] = var if a.fixed else xr.Variable(a.name, np.asarray(a.values), var.attrs)
    data = {
        name: xr.Variable(dims, da.empty(shape, dtype=v.dtype, chunks=chunks), v.attrs)
        for name, v in probe.data_vars.items()
    }
    return xr.Dataset(data, coords=coords, attrs=dict(probe.attrs))


def _differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    labels = {
        "robot": "robot (model, force bounds or gravity)",
        "grid": "grid",
        "metrics": f"metrics ({','.join(old.get('metrics', []))} vs {','.join(new['metrics'])})",
        "desired": "desired sets of wfw or dw (--wrench-box, --accel-box or --speed)",
        "chunks": f"block layout ({old.get('chunks')} vs {new['chunks']}; --chunk-poses)",
        "chunk": f"kernel chunk ({old.get('chunk')} vs {new['chunk']})",
        "device": f"device ({old.get('device')} vs {new['device']})",
        "version": f"cablecap version ({old.get('version')} vs {new['version']})",
        "reduce": f"reduction ({old.get('reduce')} vs {new.get('reduce')}; --reduce)",
    }
    keys = list(dict.fromkeys([*new, *old]))
    return [labels.get(k, k) for k in keys if old.get(k) != new.get(k)]


def _open_or_create(
    path: Path, template: Callable[[], xr.Dataset], settings: dict[str, Any]
) -> None:
    text = json.dumps(settings, sort_keys=True)
    if path.exists():
        import zarr

        try:
            old_text = zarr.open_group(str(path), mode="r").attrs.get(SETTINGS_ATTR)
        except Exception:  # noqa: BLE001 - any unreadable store gets the same message
            old_text = None
        if not isinstance(old_text, str) or not (path / _META / "done").is_dir():
            raise InputError(
                f"{path} exists and is not a cablecap store; remove it or choose another path"
            )
        old = json.loads(old_text)
        diff = _differences(old, settings)
        if diff:
            raise InputError(
                f"{path} was made with other settings ({'; '.join(diff)}); "
                f"refusing to mix results: remove it or choose another path"
            )
        return
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex}")
    try:
        ds = template()
        ds.attrs[SETTINGS_ATTR] = text
        ds.to_zarr(str(tmp), compute=False, mode="w-", consolidated=False)
        import zarr

        zarr.open_group(str(tmp), mode="r+").require_group(_META)
        (tmp / _META / "done").mkdir()
        os.rename(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _execute(
    job: _Job, todo: list[int], scheduler: str | Client | None, on_done: Callable[[], None]
) -> None:
    if not todo:
        return
    if scheduler is None or scheduler == "threads":
        from dask.base import compute
        from dask.callbacks import Callback
        from dask.delayed import delayed

        tasks = [delayed(_run_block, pure=False)(job, i) for i in todo]
        keys = {t.key for t in tasks}

        class _Count(Callback):
            def _posttask(self, key: Any, *args: Any) -> None:
                if key in keys:
                    on_done()

        with _Count():
            compute(*tasks, scheduler="threads", num_workers=os.cpu_count() or 1)
        return
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = client.map(_run_block, [job] * len(todo), todo, pure=False)
        try:
            for fut in as_completed(futures):
                fut.result()
                on_done()
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own:
            client.close()


def run_grid(
    robot: Robot,
    grid: Grid,
    metrics: Sequence[str],
    store: str | os.PathLike[str],
    *,
    chunk_poses: int | None = None,
    scheduler: str | Client | None = None,
    progress: Progress | None = None,
    chunk: int | None = None,
    device: str | None = None,
    reduce: Reduction | Mapping[str, str] | None = None,
    desired_wrenches: object = None,
    desired_accelerations: object = None,
    desired_speed: float = 0.0,
    braking_directions: int | ArrayLike = BRAKING_DIRECTIONS,
) -> xr.Dataset:
    """Evaluate ``metrics`` over ``grid`` into the Zarr store ``store``, resumably.

    Parameters
    ----------
    chunk_poses : poses per block (= Zarr chunk); default :func:`auto_chunk_poses`.
    scheduler : ``None`` (local threads, all cores), a ``dask.distributed`` address
        (``"tcp://host:8786"``) or a :class:`distributed.Client`.
    progress : called with ``(blocks done, blocks in all)``, first with the blocks already
        done in the store, then after every block.
    chunk : poses per compiled call inside a block (see :func:`cablecap.metrics.evaluate`).
    device : ``"cpu"``, ``"gpu"`` or ``None`` (JAX's default).
    reduce : axes folded away as they stream, ``{axis: op}`` or a
        :class:`cablecap.workspace.Reduction` (see :func:`cablecap.workspace.evaluate_grid`);
        blocks are then cut over the kept axes, ``chunk_poses`` kept cells each.
    desired_wrenches, desired_accelerations, desired_speed : the desired sets of the
        conditions ``wfw`` and ``dw``, as :func:`cablecap.workspace.evaluate_grid` takes
        them; recorded in the store's settings.
    braking_directions : the directions of ``braking_mcs`` (a count or an array ``(K, d)``),
        recorded in the store's settings.

    Returns
    -------
    The store opened lazily (dask-backed), the same variables, coordinates and attributes
    as :func:`cablecap.workspace.evaluate_grid` plus the ``cablecap_settings`` attribute.
    """
    path = Path(store)
    metrics = tuple(metrics)
    problem = registry.unknown(metrics, registry.GRID_SCOPES)
    if problem or not metrics:
        raise InputError(problem or f"no metrics; known: {', '.join(registry.names('pose'))}")
    if "wfw" in metrics and desired_wrenches is None:
        raise InputError("metric 'wfw' needs desired_wrenches (vertices or a box)")
    # Only the sets that the metrics use: they key the store (another speed changes no
    # store without dw).
    sets: dict[str, Any] = {}
    if "wfw" in metrics:
        sets["desired_wrenches"] = desired_wrenches
    if "dw" in metrics:
        sets.update(desired_accelerations=desired_accelerations, desired_speed=desired_speed)
    if "braking_mcs" in metrics:
        sets["braking_directions"] = braking_directions
    if chunk is not None and chunk < 1:
        raise InputError(f"chunk must be at least 1, got {chunk}")
    with device_scope(device):  # refuse an unavailable device before anything is written
        pass
    red = None if reduce is None else reduction(grid, reduce, metrics)
    kept = grid if red is None else kept_grid(grid, red)
    shape = kept.shape
    chunks = block_chunks(shape, chunk_poses or auto_chunk_poses(kept.size))
    settings = _settings(robot, grid, metrics, chunks, chunk, device, red, sets)
    with device_scope(device):
        _open_or_create(path, lambda: _template(robot, grid, metrics, chunks, red, sets), settings)
    total = _n_blocks(shape, chunks)
    todo = [i for i in range(total) if not _marker(str(path), str(i)).exists()]
    done = total - len(todo)
    if progress is not None:
        progress(done, total)

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    job = _Job(str(path.resolve()), robot, grid, _inputs(metrics), chunks, chunk, device, red, sets)
    _execute(job, todo, scheduler, tick)
    grid_metrics = [m for m in metrics if registry.METRICS[m].scope == "grid"]
    if grid_metrics and not _marker(str(path), "mcs").exists():
        _store_mcs(str(path), grid, grid_metrics, chunks)
        _mark(str(path), "mcs")
    if not _marker(str(path), "complete").exists():
        _mark(str(path), "complete")
    return xr.open_zarr(str(path), consolidated=False)


def _mcs_tiles(shape: Sequence[int], chunks: Sequence[int]) -> tuple[int, ...]:
    """Tile shape of the MCS step: whole blocks, :data:`MCS_TILE_POSES` poses or more where
    the grid has them, cut in C order like :func:`block_chunks`."""
    tile = list(block_chunks(shape, max(MCS_TILE_POSES, int(np.prod(chunks)))))
    for ax, (t, c, n) in enumerate(zip(tile, chunks, shape, strict=True)):
        if t < n:  # a cut axis: tile borders on block borders
            tile[ax] = max(c, t // c * c)
    return tuple(tile)


def _store_mcs(path: str, grid: Grid, names: Sequence[str], chunks: tuple[int, ...]) -> None:
    """MCS from the stored SEACM and kappa, tile by tile (:func:`_mcs_tiles`), each from its
    tile and a halo around it (:func:`cablecap.controllable_speed.mcs_region`): memory is one tile
    and its halo."""
    # chunks=None: lazily indexed arrays, so an isel reads only the chunks it touches.
    source = xr.open_zarr(path, consolidated=False, chunks=None)[["seacm", "kappa"]]
    dims, periodic, step = grid_axes(source["seacm"])
    cache: dict[tuple[bytes, ...], tuple[np.ndarray, np.ndarray]] = {}

    def read(index: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        # Both shapes of a tile start from the same halo: read it once.
        key = tuple(ix.tobytes() for ix in index)
        if key not in cache:
            part = source.isel(dict(zip(dims, index, strict=True)))  # outer indexing
            cache[key] = part["seacm"].values, part["kappa"].values
        return cache[key]

    tiles = _mcs_tiles(grid.shape, chunks)
    for t in range(_n_blocks(grid.shape, tiles)):
        region = _block_region(grid.shape, tiles, t)
        cache.clear()
        out = {
            n: (dims, mcs_region(read, grid.shape, region, step, periodic, shape=_shape(n))[0])
            for n in names
        }
        _write_region(xr.Dataset(out), path, dict(zip(dims, region, strict=True)))


def is_complete(store: str | os.PathLike[str]) -> bool:
    """Whether ``store`` holds a finished :func:`run_grid` run."""
    return _marker(str(store), "complete").exists()
