"""The options several commands take, declared once, and the groups they come in.

Typer has no parameter groups, so :func:`grouped` makes them: a command declares one
parameter of a group's type (``overrides: ModelOptions``) and gets the group's options on
its command line, gathered back into one value when it runs.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, NamedTuple, get_type_hints

import numpy as np
import typer

from ..grid import Grid
from ..model import Robot
from ._app import Command, app, guard
from ._inputs import axes_grid, load_model, read_waypoints

ModelArg = Annotated[str, typer.Argument(help="built-in robot name or model file")]
QuietOpt = Annotated[bool, typer.Option("--quiet", help="no progress on standard error")]
DegOpt = Annotated[bool, typer.Option("--deg", help="angles given in degrees")]
FixOpt = Annotated[list[str] | None, typer.Option("--fix", help="NAME=VALUE (repeatable)")]


class ModelOptions(NamedTuple):
    """What a command may change of the model it reads: force bounds, gravity, the CASPR
    cable set, a hybrid robot's joint actuator bounds and the cables' diameters."""

    f_min: Annotated[
        str | None,
        typer.Option("--f-min", help="minimum cable force, N: one value or one per cable"),
    ] = None
    f_max: Annotated[
        str | None,
        typer.Option("--f-max", help="maximum cable force, N: one value or one per cable"),
    ] = None
    gravity: Annotated[str | None, typer.Option(help="gravity vector gx,gy,gz in m/s^2")] = None
    cable_set: Annotated[str | None, typer.Option(help="CASPR cable set id")] = None
    tau_max: Annotated[
        str | None,
        typer.Option(
            "--tau-max",
            help="joint actuator bounds of a hybrid robot (+-value, N m or N): one value or "
            "one per actuated coordinate (default: a CASPR file's actuators are unbounded)",
        ),
    ] = None
    cable_diameter: Annotated[
        str | None,
        typer.Option(help="cable diameter, m (clearance, ifw): one value or one per cable"),
    ] = None

    def load(self, model: str) -> Robot:
        """The robot ``model`` names (built-in or file), with these overrides."""
        return load_model(model, **self._asdict())


class WaypointOptions(NamedTuple):
    """The waypoints of a path, typed or from a file."""

    waypoints: Annotated[
        str | None,
        typer.Option(help='waypoints "q;q;...", each q comma-separated in the robot\'s order'),
    ] = None
    path: Annotated[
        Path | None,
        typer.Option(
            "--path", help="waypoints file: .npy (k, d) array, or CSV (one waypoint a line)"
        ),
    ] = None
    deg: DegOpt = False

    def read(self, robot: Robot) -> np.ndarray:
        """The waypoints ``(k, d)``, angles in radians."""
        return read_waypoints(robot, self.waypoints, self.path, self.deg)


class GridOptions(NamedTuple):
    """A grid of poses: ranges along some coordinates, the others fixed."""

    axis: Annotated[
        list[str] | None, typer.Option("--axis", help="NAME=START:STOP:STEP (repeatable)")
    ] = None
    fix: FixOpt = None
    deg: Annotated[bool, typer.Option("--deg", help="angle ranges in degrees")] = False

    def grid(self, robot: Robot) -> Grid:
        """The grid of ``--axis`` and ``--fix``."""
        return axes_grid(robot, self.axis, self.fix, self.deg)


#: The types :func:`grouped` expands.
GROUPS: tuple[type, ...] = (ModelOptions, WaypointOptions, GridOptions)


def grouped[F: Callable[..., Any]](command: F) -> F:
    """``command`` with each parameter of a type in :data:`GROUPS` replaced, in its
    signature, by that group's options (their names, types and defaults), and the group's
    value built from them when it is called."""
    hints = get_type_hints(command, include_extras=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, type] = {}
    for p in inspect.signature(command).parameters.values():
        kind = hints.get(p.name, p.annotation)
        if kind not in GROUPS:
            params.append(p.replace(annotation=kind))
            continue
        groups[p.name] = kind
        fields = get_type_hints(kind, include_extras=True)
        params.extend(
            inspect.Parameter(
                name,
                inspect.Parameter.KEYWORD_ONLY,
                default=kind._field_defaults[name],
                annotation=fields[name],
            )
            for name in kind._fields
        )
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise TypeError(f"{command.__name__}: option groups share a name: {names}")

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        for name, kind in groups.items():
            kwargs[name] = kind(**{f: kwargs.pop(f) for f in kind._fields})  # type: ignore[attr-defined]
        return command(*args, **kwargs)

    # Positional-or-keyword parameters may not follow keyword-only ones in a signature;
    # typer passes every parameter by name, so all become keyword-only after the first.
    ordered, seen_keyword = [], False
    for p in params:
        seen_keyword = seen_keyword or p.kind is inspect.Parameter.KEYWORD_ONLY
        ordered.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY) if seen_keyword else p)
    run.__signature__ = inspect.Signature(ordered, return_annotation=None)  # type: ignore[attr-defined]
    run.__annotations__ = {p.name: p.annotation for p in ordered}
    return run  # type: ignore[return-value]


def command[F: Callable[..., Any]](name: str | None = None) -> Callable[[F], F]:
    """Register a function as a command (named ``name``, default its own name with
    dashes): its option groups expanded (:func:`grouped`), its errors one line
    (:func:`~cablecap.cli._app.guard`)."""

    def register(fn: F) -> F:
        app.command(name, cls=Command)(guard(grouped(fn)))
        return fn

    return register
