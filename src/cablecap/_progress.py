"""Progress callbacks: how a long computation says how far it is, without drawing anything.

A library function that can take more than a second takes a keyword-only ``progress``
(default None): a callable ``progress(stage, done, total)`` called with the name of the
stage that runs, how many of its units are done (0 as it starts) and how many it has
(None where that is not known in advance, as for an optimiser's evaluations). A stage may
end before ``done`` reaches ``total`` (a simulation whose robots all stopped early): the
next stage, or the function's return, ends it. The command line draws them (a bar on a
terminal, a line now and then otherwise); the library never prints.
"""

from __future__ import annotations

from collections.abc import Callable

#: ``progress(stage, done, total)``: see the module docstring.
type Progress = Callable[[str, int, int | None], None]


def tell(progress: Progress | None, stage: str, done: int = 0, total: int | None = 1) -> None:
    """Call ``progress`` when there is one (a stage of one unit by default)."""
    if progress is not None:
        progress(stage, done, total)


def counter(progress: Progress | None, stage: str, total: int) -> Callable[[int], None] | None:
    """An ``advance(n)`` callback (``n`` more units done, the form of
    :func:`cablecap.workspace.evaluate_grid`'s ``progress``) reporting ``stage`` to
    ``progress``; None without one. The stage is reported as started."""
    if progress is None:
        return None
    report = progress
    report(stage, 0, total)
    done = 0

    def advance(n: int) -> None:
        nonlocal done
        done += n
        report(stage, done, total)

    return advance


def within(progress: Progress | None, name: str) -> Progress | None:
    """``progress`` reporting a callee's stages as ``"NAME: STAGE"`` (two calls of one
    function then read as two stages); None without one."""
    if progress is None:
        return None
    report = progress

    def named(stage: str, done: int, total: int | None) -> None:
        report(f"{name}: {stage}", done, total)

    return named
