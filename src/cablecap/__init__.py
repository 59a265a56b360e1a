"""cablecap: how fast and how sharply a cable-driven robot can move, pose by pose.

The public surface is what this module exports; data flows one way:
model -> multibody (the dynamics) -> sets -> metrics -> studies (workspace, controllable
speed, paths, motions, design) -> plot / report / cli; ``tests/test_architecture.py`` holds
the layers. No submodule is named like a public function: ``cablecap.dynamics`` is the
function, its module :mod:`cablecap.multibody`.

``import cablecap`` loads only the model classes and the built-in robots; every other
public name is imported on first use (PEP 562), so xarray, dask, matplotlib, zarr and SciPy's
optimizers load only when something needs them. ``from cablecap import X``,
``cablecap.X`` and ``dir(cablecap)`` work as if everything were imported eagerly.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import robots
from ._cache import disable_program_cache, enable_compilation_cache, enable_program_cache
from ._errors import (
    CablecapError,
    CablecapWarning,
    InertiaWarning,
    InputError,
    LoadError,
    ModelError,
    ModelWarning,
    SolverError,
)
from ._stiffness import FlexureVSD, SeriesSpring, TorsionVSD
from ._version import __version__ as __version__
from .model import Attachment, Cable, Link, Pulley, Robot, Spring
from .shapes import Box, Capsule, ConvexMesh, Cylinder, HalfSpace, Sphere, load_mesh

if TYPE_CHECKING:
    from .bounds import SeacmBounds
    from .braking import (
        BrakingMCS,
        BrakingProfile,
        BrakingSpeed,
        braking_directions,
        braking_mcs,
        braking_speed,
    )
    from .controllable_speed import mcs, mcs_dataset
    from .grid import Grid, make_grid
    from .interference import Clearances, clearance, clearances, interference_free
    from .kinematics import ForwardKinematics, forward_kinematics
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
    from .multibody import Dynamics, cable_lengths, dynamics
    from .paths import capability_map, profile, resample, task_scaling
    from .simulation import Trajectory, simulate
    from .stiffness import cable_stiffness
    from .tension_distribution import Tensions, tensions
    from .timeopt import TimeOptimal, time_optimal
    from .tracking import Gains, perturbed, robustness, track
    from .validate import (
        BrakingValidation,
        ControllabilityCheck,
        MCSValidation,
        check_braking,
        positive_controllability,
        validate_braking,
        validate_mcs,
    )
    from .workspace import (
        components,
        evaluate_grid,
        label_components,
        volume_fraction,
    )

#: Submodule -> the public names it defines, imported when a name is first looked up.
_EXPORTS: dict[str, str] = {
    "bounds": "SeacmBounds",
    "braking": (
        "BrakingMCS BrakingProfile BrakingSpeed braking_directions braking_mcs braking_speed"
    ),
    "multibody": "Dynamics cable_lengths dynamics",
    "stiffness": "cable_stiffness",
    "controllable_speed": "mcs mcs_dataset",
    "kinematics": "ForwardKinematics forward_kinematics",
    "metrics": (
        "acm box capability_radius capacity_margin dynamic_margin evaluate kappa seacm "
        "seacm_bounds speed_bound static_equilibrium wrench_closure wrench_feasibility"
    ),
    "modelfile": "load save",
    "motion": "trajectory",
    "paths": "capability_map profile resample task_scaling",
    "simulation": "Trajectory simulate",
    "tension_distribution": "Tensions tensions",
    "timeopt": "TimeOptimal time_optimal",
    "tracking": "Gains perturbed robustness track",
    "validate": (
        "BrakingValidation ControllabilityCheck MCSValidation check_braking "
        "positive_controllability validate_braking validate_mcs"
    ),
    "grid": "Grid make_grid",
    "interference": "Clearances clearance clearances interference_free",
    "workspace": "components evaluate_grid label_components volume_fraction",
}
#: Public name -> the submodule defining it.
_LAZY: dict[str, str] = {
    name: module for module, names in _EXPORTS.items() for name in names.split()
}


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


__all__ = [
    "load_mesh",
    "interference_free",
    "clearances",
    "clearance",
    "Sphere",
    "SeriesSpring",
    "FlexureVSD",
    "TorsionVSD",
    "cable_stiffness",
    "HalfSpace",
    "Cylinder",
    "ConvexMesh",
    "Clearances",
    "Capsule",
    "Box",
    "Attachment",
    "BrakingMCS",
    "BrakingProfile",
    "BrakingSpeed",
    "BrakingValidation",
    "Cable",
    "ControllabilityCheck",
    "CablecapError",
    "CablecapWarning",
    "InertiaWarning",
    "ModelWarning",
    "Dynamics",
    "ForwardKinematics",
    "Gains",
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
    "braking_directions",
    "braking_mcs",
    "braking_speed",
    "cable_lengths",
    "capability_map",
    "capability_radius",
    "capacity_margin",
    "check_braking",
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
    "perturbed",
    "profile",
    "resample",
    "robustness",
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
    "track",
    "trajectory",
    "validate_braking",
    "validate_mcs",
    "volume_fraction",
    "wrench_closure",
    "wrench_feasibility",
]
