"""The ``cablecap`` command line: the paper's case studies, workspaces, single poses, models.

Every command takes MODEL as a built-in robot name (``cablecap robots`` lists them) or a
model file (TOML, CASPR ``*_bodies.xml`` or WireX ``*.wcrfx``). Bad usage or bad input
exits with code 2 and one line on standard error, never a traceback, and is found before
JAX loads: the arguments, the model file, metric names, grids and paths are checked by the
library's JAX-free modules (:mod:`cablecap.registry`, :mod:`cablecap.grid`, the model and
its loaders) before a command loads the kernels.

Commands that take more than a second show their progress on standard error (a bar on a
terminal, a line per stage and per tenth of it otherwise; ``--quiet`` turns it off), from
the library's ``progress`` callbacks; standard output holds the result alone.

Compiled kernels are kept on disk (``$CABLECAP_CACHE_DIR``, else the user's cache
directory), so only the first run of a command compiles; the global ``--no-cache`` option
or ``CABLECAP_NO_CACHE=1`` turn that off. Heavy modules (xarray, dask, matplotlib) are
imported by the commands that need them, not here.

The commands live in private modules by subject; importing them registers each on
:data:`app` in the order ``cablecap --help`` lists them.
"""

from __future__ import annotations

# The order ``cablecap --help`` lists the commands in.
# isort: off
from . import _study, _motion, _track, _paper, _design  # noqa: F401

# isort: on
from ._app import app, main
from ._inputs import load_model

__all__ = ["app", "load_model", "main"]
