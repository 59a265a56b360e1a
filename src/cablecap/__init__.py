"""cablecap: how fast and how sharply a cable-driven robot can move, pose by pose."""

from . import robots
from ._errors import CablecapError, InputError, LoadError, ModelError
from .dynamics import Dynamics, dynamics
from .model import Attachment, Cable, Link, Robot

__version__ = "0.1.0"

__all__ = [
    "Attachment",
    "CablecapError",
    "Cable",
    "Dynamics",
    "InputError",
    "Link",
    "LoadError",
    "ModelError",
    "Robot",
    "dynamics",
    "robots",
]
