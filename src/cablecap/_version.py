"""cablecap's version, from the installed distribution's metadata (pyproject.toml's).

A module of its own so that the package, the CLI and the writers of Datasets and stores
read it without importing the package's ``__init__`` from below.
"""

from __future__ import annotations

import importlib.metadata

try:
    __version__ = importlib.metadata.version("cablecap")
except importlib.metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
    __version__ = "0+unknown"
