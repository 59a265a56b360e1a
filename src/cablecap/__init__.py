"""cablecap: how fast and how sharply a cable-driven robot can move, pose by pose.

The public surface is what this module exports; data flows one way:
model -> dynamics -> sets -> metrics -> workspace / mcs / paths -> plot / report / cli.
"""

from . import robots
from ._errors import CablecapError, InputError, LoadError, ModelError
from .dynamics import Dynamics, dynamics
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
    speed_bound,
    static_equilibrium,
    wrench_closure,
    wrench_feasibility,
)
from .model import Attachment, Cable, Link, Robot
from .modelfile import load, save
from .paths import capability_map, profile, resample, task_scaling
from .simulate import Trajectory, simulate
from .validate import ControllabilityCheck, MCSValidation, positive_controllability, validate_mcs
from .workspace import (
    Grid,
    components,
    evaluate_grid,
    label_components,
    make_grid,
    volume_fraction,
)

__version__ = "0.1.0"

__all__ = [
    "Attachment",
    "Cable",
    "ControllabilityCheck",
    "CablecapError",
    "Dynamics",
    "Grid",
    "InputError",
    "Link",
    "LoadError",
    "MCSValidation",
    "ModelError",
    "Robot",
    "Trajectory",
    "acm",
    "box",
    "capability_map",
    "capability_radius",
    "capacity_margin",
    "components",
    "dynamic_margin",
    "dynamics",
    "evaluate",
    "evaluate_grid",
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
    "simulate",
    "speed_bound",
    "static_equilibrium",
    "task_scaling",
    "validate_mcs",
    "volume_fraction",
    "wrench_closure",
    "wrench_feasibility",
]
