"""The options every command that reads a model takes, declared once."""

from __future__ import annotations

from typing import Annotated

import typer

ModelArg = Annotated[str, typer.Argument(help="built-in robot name or model file")]
FMinOpt = Annotated[
    str | None, typer.Option("--f-min", help="minimum cable force, N: one value or one per cable")
]
FMaxOpt = Annotated[
    str | None, typer.Option("--f-max", help="maximum cable force, N: one value or one per cable")
]
GravityOpt = Annotated[str | None, typer.Option(help="gravity vector gx,gy,gz in m/s^2")]
CableSetOpt = Annotated[str | None, typer.Option(help="CASPR cable set id")]
TauMaxOpt = Annotated[
    str | None,
    typer.Option(
        "--tau-max",
        help="joint actuator bounds of a hybrid robot (+-value, N m or N): one value or "
        "one per actuated coordinate",
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", help="no progress on standard error")]
