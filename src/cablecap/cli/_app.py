"""The ``cablecap`` application: its options, the one-line errors, progress bars and the
switch that loads the kernels once a command's input is checked."""

from __future__ import annotations

import functools
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Annotated, Any, NoReturn

import typer

from .. import _cache
from .._errors import CablecapError, CablecapWarning, ModelWarning
from .._version import __version__


def _without_flag_types[P](params: list[P]) -> list[P]:
    """Flags take no value, yet typer's help writes a type after them (``--deg <bool>``,
    ``--help <bool>``): an empty metavar there, which both help formatters print as is."""
    for p in params:
        if getattr(p, "is_flag", False) and getattr(p, "metavar", "") is None:
            p.metavar = ""  # type: ignore[attr-defined]
    return params


class Command(typer.core.TyperCommand):
    """A command whose --help shows no type after its flags."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _without_flag_types(super().get_params(ctx))


#: click's usage errors (a missing or unknown option, a value of the wrong type, an unknown
#: command) and the one that asks for the help, from the module defining typer.BadParameter:
#: click itself, or the copy of it a newer typer vendors (typer exports neither).
_CLICK_ERRORS = sys.modules[typer.BadParameter.__module__]
_UsageError: type[Exception] = _CLICK_ERRORS.UsageError
_NoArgsIsHelp: type[Exception] | tuple[()] = getattr(_CLICK_ERRORS, "NoArgsIsHelpError", ())


def _one_line_usage[T](call: Callable[[], T]) -> T:
    """``call()``, a click usage error turned into this module's one line and exit code 2
    (click writes the usage, a hint and a box)."""
    try:
        return call()
    except _NoArgsIsHelp:
        raise
    except _UsageError as exc:
        ctx = getattr(exc, "ctx", None)
        path = ctx.command_path if ctx is not None else "cablecap"
        fail(f"{exc.format_message()} (see '{path} --help')")  # type: ignore[attr-defined]


class _Group(typer.core.TyperGroup):
    """The ``cablecap`` group: its --help shows no type after its flags, and a usage error
    (of the group's options, the command's name or the command's options) is one line."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _without_flag_types(super().get_params(ctx))

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        return _one_line_usage(lambda: super(_Group, self).parse_args(ctx, args))

    def invoke(self, ctx: Any) -> Any:
        # Resolves the command and parses its arguments, then runs it.
        return _one_line_usage(lambda: super(_Group, self).invoke(ctx))


app = typer.Typer(
    cls=_Group,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Motion capability of cable-driven robots (available acceleration set, SEACM, MCS).",
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"cablecap {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    ctx: typer.Context,
    no_cache: Annotated[
        bool,
        typer.Option(
            "--no-cache",
            envvar=_cache.NO_CACHE_ENV,
            help="do not read or keep compiled kernels on disk (cablecap's and JAX's caches)",
        ),
    ] = False,
    cache_dir: Annotated[
        Path | None,
        typer.Option(
            envvar=_cache.CACHE_DIR_ENV,
            help="compilation cache folder (default: the user's cache directory)",
        ),
    ] = None,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="print the version"),
    ] = False,
    strict: Annotated[
        bool,
        typer.Option(
            "--strict",
            help="refuse a model that loads only with a warning (a non-physical inertia)",
        ),
    ] = False,
) -> None:
    if strict:
        # For the command's run only: the app may run inside a Python process (tests).
        scope = warnings.catch_warnings()
        scope.__enter__()
        warnings.simplefilter("error", ModelWarning)
        ctx.call_on_close(lambda: scope.__exit__(None, None, None))
    if no_cache:
        ctx.call_on_close(_cache.disable_program_cache())
        return
    folder = cache_dir.expanduser() if cache_dir is not None else _cache.default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        # Not worth failing the command for: it just compiles, as with --no-cache.
        reason = exc.strerror or str(exc)
        typer.echo(f"cablecap: warning: no compilation cache ({folder}: {reason})", err=True)
        return
    # Turned on by the command once its input is checked (kernels): JAX loads only then.
    ctx.meta[_CACHE_FOLDER] = folder


#: ``click.Context.meta`` key of the compilation cache folder the global options chose.
_CACHE_FOLDER = "cablecap.cache_folder"


def kernels(ctx: typer.Context) -> None:
    """The input is checked: from here on the command computes. Turns JAX's compilation
    cache on in the folder the global options chose (which imports JAX), restored when the
    command ends, so that the app run inside a Python process (tests, notebooks) leaves
    that process's JAX options as they were."""
    folder = ctx.meta.pop(_CACHE_FOLDER, None)
    if folder is not None:
        ctx.find_root().call_on_close(_cache.scoped_compilation_cache(folder))


class Bar:
    """A command's progress on standard error, fed by the library's ``progress(stage,
    done, total)`` callbacks (:mod:`cablecap._progress`): a rich bar on a terminal; else
    a line ``TITLE: STAGE DONE/TOTAL`` as each stage starts and at each tenth of it (each
    10 units where the total is unknown), so that logs stay short and standard output
    holds the result alone. ``quiet``: nothing."""

    def __init__(self, title: str, *, quiet: bool = False) -> None:
        self.title = title
        self.quiet = quiet
        self._live: Any = None
        self._task: Any = None
        self._stage: str | None = None
        self._shown = -1  # the last tenth (or ten units) written of the current stage

    def __enter__(self) -> Bar:
        if not self.quiet and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._live = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._live.start()
            self._task = self._live.add_task(self.title, total=None)
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        if self.quiet:
            return
        if self._live is not None:
            self._live.update(
                self._task, description=f"{self.title}: {stage}", completed=done, total=total
            )
            return
        new = stage != self._stage
        if new:
            self._stage, self._shown = stage, -1
        if total is None:
            mark = done // 10
        else:
            mark = 10 * done // total if total > 0 else 10
        if mark > self._shown and (new or total != 1):
            self._shown = mark
            count = "" if total == 1 else f" {done}" if total is None else f" {done}/{total}"
            typer.echo(f"{self.title}: {stage}{count}", err=True)

    def note(self, message: str) -> None:
        """A line of the command's own on standard error, above a live bar."""
        if self._live is not None:
            self._live.console.print(message, markup=False, highlight=False)
        else:
            typer.echo(message, err=True)


def forces_figure(ds: Any, time: Any, path: Path, title: str) -> tuple[Path, ...]:
    """The cable forces of a motion dataset (``forces``, ``f_min``, ``f_max`` over
    ``cable``) against ``time`` (s), saved to ``path`` as PNG and PDF."""
    import matplotlib.pyplot as plt

    from .. import plot

    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    cables = [str(c) for c in ds.cable.values]
    plot.tension_profiles(
        time, ds.forces.values, ds.f_min.values, ds.f_max.values, ax=ax, cables=cables, title=title
    )
    written = plot.save(fig, path)
    plt.close(fig)
    return written


def fail(message: str) -> NoReturn:
    """``cablecap: error: MESSAGE`` on standard error, on one line, and exit code 2."""
    typer.echo(f"cablecap: error: {' '.join(message.split())}", err=True)
    raise typer.Exit(2)


def _one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """``cablecap: warning: MESSAGE`` on standard error, on one line: where in cablecap's
    source it was raised is no business of the user's (another library's warning keeps its
    category's name)."""
    text = " ".join(str(message).split())
    if not issubclass(category, CablecapWarning):
        text = f"{category.__name__}: {text}"
    typer.echo(f"cablecap: warning: {text}", err=True)


def guard[F: Callable[..., Any]](fn: F) -> F:
    """Turn the project's errors (and unreadable files) into exit code 2 with one line, and
    its warnings into one line each."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _one_line_warning
                return fn(*args, **kwargs)
        except (CablecapError, ModelWarning) as exc:  # a warning raised under --strict
            fail(str(exc))
        except OSError as exc:
            fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))

    return wrapper  # type: ignore[return-value]


def main() -> None:  # pragma: no cover - console entry point
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)
