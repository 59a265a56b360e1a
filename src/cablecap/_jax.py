"""JAX plumbing shared by the kernels: float64 scope and chunked batching.

cablecap never flips JAX's global ``jax_enable_x64`` flag on import (a library must not
mutate global options). Instead every public entry point runs inside
``jax.enable_x64(True)`` through :func:`float64`, so kernels trace and run in float64
whatever the caller's global setting is.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax


def float64[**P, R](fn: Callable[P, R]) -> Callable[P, R]:
    """Run ``fn`` with JAX's 64-bit mode on (scoped, not global)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with jax.enable_x64(True):
            return fn(*args, **kwargs)

    return wrapper
