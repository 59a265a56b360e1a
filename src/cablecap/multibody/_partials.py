"""Forward-mode derivatives: one jvp per coordinate, with the entries that cannot depend on
a coordinate found from the program and kept as structural zeros."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend import core as jcore

from .. import _soa as s
from .._soa import Scalar
from ._kinematics import is_dense

Array = jax.Array


# ---------------------------------------------------------------------------------------------
# Forward-mode derivatives: one jvp per coordinate, structural zeros kept as constants
# ---------------------------------------------------------------------------------------------


def dependencies(f: Callable[..., list[Array]], like: Array, n: int) -> list[set[int]]:
    """For each output of ``f(x_0, ..., x_{n-1})``, the inputs along which its derivative is
    not identically zero: read off the jaxpr of its d tangent maps, where JAX's symbolic zero
    tangents (an output that no path from x_j reaches with a nonzero derivative, e.g. a mass
    matrix entry along a translation) come out as broadcast literal zeros. Exact for what
    JAX knows symbolically, never wrong: a derivative that only cancels numerically (R^T R)
    is kept."""
    spec = jax.ShapeDtypeStruct(like.shape, like.dtype)

    def tangents(*xs: Array) -> list[list[Array]]:
        out = []
        for j in range(n):

            def along(x: Array, j: int = j) -> list[Array]:
                return f(*xs[:j], x, *xs[j + 1 :])

            out.append(jax.jvp(along, (xs[j],), (jnp.ones_like(xs[j]),))[1])
        return out

    jaxpr = jax.make_jaxpr(tangents)(*[spec] * n).jaxpr
    producer = {v: eqn for eqn in jaxpr.eqns for v in eqn.outvars}

    def zero(v: object) -> bool:
        if isinstance(v, jcore.Literal):
            return bool(np.all(np.asarray(v.val) == 0))
        eqn = producer.get(v)  # type: ignore[call-overload]
        if eqn is None or eqn.primitive.name not in _PASS_ZERO:
            return False
        return zero(eqn.invars[0])

    outs = jaxpr.outvars
    k = len(outs) // n if n else 0
    return [{j for j in range(n) if not zero(outs[j * k + i])} for i in range(k)]


#: Primitives that carry a zero through unchanged (how JAX instantiates a symbolic zero).
_PASS_ZERO = frozenset({"broadcast_in_dim", "convert_element_type", "reshape", "copy"})


def linearized(g: Callable[[Array], Array], q: Array) -> tuple[Array, Array]:
    """``g(q)`` for ``q (d, B)`` (any shape ``(..., B)``) and its Jacobian ``(d, ..., B)``:
    ``g`` traced once, its tangent map vmapped over the d unit tangents (the dense form)."""
    values, tangent = jax.linearize(g, q)
    eye = jnp.broadcast_to(jnp.eye(q.shape[0], dtype=q.dtype)[:, :, None], (q.shape[0], *q.shape))
    return values, jax.vmap(tangent)(eye)


def linearized_entries(
    f: Callable[[list[Array]], Sequence[Scalar]], qs: Sequence[Array]
) -> tuple[Array, Array]:
    """:func:`linearized` of a function of the coordinates' list that returns a list of
    entries (constants among them): values ``(n, B)`` and Jacobian ``(d, n, B)``."""
    like = qs[0]
    return linearized(
        lambda x: jnp.stack([s.as_array(v, like) for v in f(list(x))]), s.stack(qs, like)
    )


#: :func:`dependencies` results by (what is differentiated, :func:`fold_key` of its
#: robot, coordinates, batch type): tracing the spatial robot's kappa asked 13 times, 11 of
#: them for the same bodies' kinematics (one per derivative of M), each a trace of d jvps.
_DEPENDENCIES: dict[tuple[object, ...], list[set[int]]] = {}


def fold_key(obj: object) -> object:
    """What decides which of a model's entries fold while tracing (:mod:`cablecap._soa`):
    its plain values (a float 0 or 1 folds a product), arrays only as arrays (a robot's
    numbers inside a kernel, a design's traced parameters), functions by identity."""
    if isinstance(obj, (bool, int, float, str, type(None))) or callable(obj):
        return obj
    if isinstance(obj, tuple):
        return tuple(fold_key(x) for x in obj)
    if dataclasses.is_dataclass(obj):
        fields = dataclasses.fields(obj)
        return (type(obj).__name__, *(fold_key(getattr(obj, f.name)) for f in fields))
    return "<array>"


def coordinate_partials(
    f: Callable[[Sequence[Array]], list[Scalar]],
    qs: Sequence[Array],
    key: tuple[object, ...] | None = None,
) -> tuple[list[Scalar], list[list[Scalar]]]:
    """``f(qs)`` and its partial derivatives ``[df/dq_0, ..., df/dq_{d-1}]`` by ``jax.jvp``,
    one coordinate at a time; outputs that do not depend on q_j get the constant 0.0, so
    sparsity (a link that q_j does not move) costs nothing downstream. (One jvp vmapped over
    all tangents makes a d times smaller program but ran 4x slower: measured, kept for the
    dense form only, :data:`DENSE_DOF`.) ``key``, when given, names ``f`` for the cache of
    its structural zeros (:data:`_DEPENDENCIES`): what ``f`` computes and
    :func:`fold_key` of the robot it reads."""
    like = qs[0]
    if is_dense(len(qs)):
        stacked, jac = linearized_entries(f, qs)
        return list(stacked), [list(row) for row in jac]

    def arrays(*xs: Array) -> list[Array]:
        return [s.as_array(v, like) for v in f(xs)]

    cached = None if key is None else (*key, len(qs), like.shape, str(like.dtype))
    deps = None if cached is None else _DEPENDENCIES.get(cached)
    if deps is None:
        deps = dependencies(arrays, like, len(qs))
        if cached is not None:
            if len(_DEPENDENCIES) > 512:
                _DEPENDENCIES.clear()
            _DEPENDENCIES[cached] = deps
    values = f(qs)
    partials: list[list[Scalar]] = []
    for j in range(len(qs)):
        if not any(j in dep for dep in deps):
            partials.append([0.0] * len(values))
            continue

        def along(x: Array, j: int = j) -> list[Array]:
            return arrays(*qs[:j], x, *qs[j + 1 :])

        _, tangent = jax.jvp(along, (qs[j],), (jnp.ones_like(qs[j]),))
        row: list[Scalar] = [t if j in dep else 0.0 for t, dep in zip(tangent, deps, strict=True)]
        partials.append(row)
    return values, partials
