"""The project's own exceptions.

Every error raised on user input is a subclass of :class:`CablecapError` (itself a
``ValueError``) and names the culprit: the link, the cable, the file and line.
"""

from __future__ import annotations


class CablecapError(ValueError):
    """Base class of every error cablecap raises on bad input."""


class ModelError(CablecapError):
    """A robot model is invalid (bad joint type, link, cable, bound, mass, inertia)."""


class InputError(CablecapError):
    """An argument to an analysis is invalid (wrong shape, NaN, bad grid)."""


class LoadError(CablecapError):
    """A model file could not be read (malformed, hostile or unsupported content)."""
