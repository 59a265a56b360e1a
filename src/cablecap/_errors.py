"""The project's own exceptions.

Every error cablecap raises is a subclass of :class:`CablecapError` (itself a
``ValueError``, as bad input is the common case) and names the culprit: the link, the cable,
the file and line, the pose.

    CablecapError
    |-- ModelError    a robot model is invalid
    |-- InputError    an argument to an analysis is invalid
    |-- LoadError     a model file could not be read
    `-- SolverError   a numerical method failed on valid input (also a RuntimeError)

and every warning is a :class:`CablecapWarning`: a model read or built with a reservation
(:class:`ModelWarning`, such as a non-physical inertia, :class:`InertiaWarning`), or a file
read with a simplification or a repair (the CASPR and WireX readers' own warnings).
``strict=True`` on :func:`cablecap.load` (``--strict`` on the command line) turns the model
warnings into errors.
"""

from __future__ import annotations


class CablecapError(ValueError):
    """Base class of every error cablecap raises."""


class ModelError(CablecapError):
    """A robot model is invalid (bad joint type, link, cable, bound, mass, inertia)."""


class InputError(CablecapError):
    """An argument to an analysis is invalid (wrong shape, NaN, bad grid)."""


class LoadError(CablecapError):
    """A model file could not be read (malformed, hostile or unsupported content)."""


class SolverError(CablecapError, RuntimeError):
    """A numerical method failed on valid input (an LP without a solution, a solver that did
    not converge): the message names the method and the problem it was given."""


class CablecapWarning(UserWarning):
    """Base class of every warning cablecap gives."""


class ModelWarning(CablecapWarning):
    """A robot model was accepted with a reservation the message states."""


class InertiaWarning(ModelWarning):
    """A link's inertia is not that of a real body (a negative principal moment, or moments
    breaking the triangle inequality I1 + I2 >= I3): the model is computed as given, as
    CASPR does, and its results describe no physical robot exactly."""
