"""cablecap: how fast and how sharply a cable-driven robot can move, pose by pose.

The public surface is what this module exports; data flows one way:
model -> dynamics -> sets -> metrics -> workspace / mcs / paths -> plot / report / cli.

``import cablecap`` loads only the model classes and the built-in robots; every other
public name is imported on first use (PEP 562), so xarray, dask, matplotlib, zarr and SciPy's
optimizers load only when something needs them. ``from cablecap import X``,
``cablecap.X`` and ``dir(cablecap)`` work as if everything were imported eagerly.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from . import robots
from ._cache import disable_program_cache, enable_compilation_cache, enable_program_cache
from ._errors import CablecapError, InputError, LoadError, ModelError, SolverError
from ._version import __version__ as __version__
from .model import Attachment, Cable, Link, Pulley, Robot, Spring

if TYPE_CHECKING:
    from .bounds import SeacmBounds
    from .dynamics import Dynamics, cable_lengths, dynamics
    from .grid import Grid, make_grid
    from .kinematics import ForwardKinematics, forward_kinematics
    from .mcs import mcs, mcs_dataset
    from .metrics import (
        acm,
        box,
        capability_radius,
        capacity_margin,
        dynamic_margin,
        evaluate,
        kappa,
        seacm,
        seacm_bounds,
        speed_bound,
        static_equilibrium,
        wrench_closure,
        wrench_feasibility,
    )
    from .modelfile import load, save
    from .motion import trajectory
    from .paths import capability_map, profile, resample, task_scaling
    from .simulate import Trajectory, simulate
    from .tensions import Tensions, tensions
    from .timeopt import TimeOptimal, time_optimal
    from .validate import (
        ControllabilityCheck,
        MCSValidation,
        positive_controllability,
        validate_mcs,
    )
    from .workspace import (
        components,
        evaluate_grid,
        label_components,
        volume_fraction,
    )

#: Public name -> the submodule defining it, imported when the name is first looked up.
_LAZY: dict[str, str] = {
    "SeacmBounds": "bounds",
    "Dynamics": "dynamics",
    "cable_lengths": "dynamics",
    "dynamics": "dynamics",
    "ForwardKinematics": "kinematics",
    "forward_kinematics": "kinematics",
    "mcs": "mcs",
    "mcs_dataset": "mcs",
    **dict.fromkeys(
        (
            "acm",
            "box",
            "capability_radius",
            "capacity_margin",
            "dynamic_margin",
            "evaluate",
            "kappa",
            "seacm",
            "seacm_bounds",
            "speed_bound",
            "static_equilibrium",
            "wrench_closure",
            "wrench_feasibility",
        ),
        "metrics",
    ),
    "load": "modelfile",
    "save": "modelfile",
    "trajectory": "motion",
    **dict.fromkeys(("capability_map", "profile", "resample", "task_scaling"), "paths"),
    "Trajectory": "simulate",
    "simulate": "simulate",
    "Tensions": "tensions",
    "tensions": "tensions",
    "TimeOptimal": "timeopt",
    "time_optimal": "timeopt",
    **dict.fromkeys(
        ("ControllabilityCheck", "MCSValidation", "positive_controllability", "validate_mcs"),
        "validate",
    ),
    **dict.fromkeys(("Grid", "make_grid"), "grid"),
    **dict.fromkeys(
        ("components", "evaluate_grid", "label_components", "volume_fraction"), "workspace"
    ),
}

#: Functions named like the submodule that defines them (``cablecap.dynamics`` is the
#: function, as it was when everything was imported eagerly).
_SHADOWED = frozenset(name for name, module in _LAZY.items() if name == module)


def __getattr__(name: str) -> Any:
    """Import a public name's submodule on first use (or a submodule by its name)."""
    module = _LAZY.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    elif name.startswith("__"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    else:
        try:
            value = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """The package's module type: importing a submodule such as ``cablecap.mcs`` sets the
    package attribute of that name to the module, which would hide the function ``mcs``;
    the function keeps the name instead."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = [
    "Attachment",
    "Cable",
    "ControllabilityCheck",
    "CablecapError",
    "Dynamics",
    "ForwardKinematics",
    "Grid",
    "InputError",
    "Link",
    "LoadError",
    "MCSValidation",
    "ModelError",
    "Pulley",
    "Robot",
    "SeacmBounds",
    "Spring",
    "SolverError",
    "Tensions",
    "TimeOptimal",
    "Trajectory",
    "acm",
    "box",
    "cable_lengths",
    "capability_map",
    "capability_radius",
    "capacity_margin",
    "components",
    "dynamic_margin",
    "dynamics",
    "enable_compilation_cache",
    "enable_program_cache",
    "disable_program_cache",
    "evaluate",
    "evaluate_grid",
    "forward_kinematics",
    "kappa",
    "label_components",
    "load",
    "make_grid",
    "mcs",
    "mcs_dataset",
    "positive_controllability",
    "profile",
    "resample",
    "robots",
    "save",
    "seacm",
    "seacm_bounds",
    "simulate",
    "speed_bound",
    "static_equilibrium",
    "task_scaling",
    "tensions",
    "time_optimal",
    "trajectory",
    "validate_mcs",
    "volume_fraction",
    "wrench_closure",
    "wrench_feasibility",
]
