"""The project's own exceptions.

Every error cablecap raises is a subclass of :class:`CablecapError` (itself a
``ValueError``, as bad input is the common case) and names the culprit: the link, the cable,
the file and line, the pose.

    CablecapError
    |-- ModelError    a robot model is invalid
    |-- InputError    an argument to an analysis is invalid
    |-- LoadError     a model file could not be read
    `-- SolverError   a numerical method failed on valid input (also a RuntimeError)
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
