"""Zonotopes: facets, signed distance, containment, support and vertices.

A zonotope here is ``Z = { c + G f : lower <= f <= upper }`` with generators ``G`` of shape
``(d, m)``, per-generator bounds and a centre offset ``c``. This module knows nothing about
robots: the available wrench and acceleration sets are built elsewhere and handed in.

The H-representation comes from the hyperplane-shifting construction. Every (d-1)-subset of
the generators spans a hyperplane; its normal ``n`` (the generalized cross product) is a facet
normal of ``Z``, both ``n`` and ``-n``, with offset ``h(n) = max_{z in Z} n.z``. This costs
``C(m, d-1)`` small determinants instead of the ``2^m`` corners and a convex hull; for
``m <= d + 1`` generators (e.g. a 6-DoF robot with 7 cables) one Householder QR gives
them all (:func:`householder_facets`).

Two layers. The analysis functions (:func:`facets`, :func:`signed_distance`, :func:`contains`,
...) are batch-first (every array may carry leading batch axes ``...`` that broadcast),
validate their input, run in JAX float64 and return numpy arrays. The kernels take and return
jnp arrays without checks, so that other modules (:mod:`cablecap.metrics`) call them inside
their own ``jit``: batch-first :func:`facets_kernel`, :func:`signed_distance_kernel`,
:func:`support_kernel`, :func:`directions_kernel`, and batch-last (:mod:`cablecap._soa`)
:func:`householder_facets` and :func:`scan_margins`.

The package's modules: the tolerances and the :class:`Facets` type (``_zonotope``), the
batch-first facet directions (``_directions``), the batch-last Householder kernel
(``_householder``), the unchecked kernels (``_kernels``), the checked functions
(``_checked``) and the vertices for plotting (``_vertices``).
"""

from __future__ import annotations

from ._checked import contains, distance_to_zonotope, facets, signed_distance, support
from ._directions import Directions, FacetArrays, cross_normals, directions_kernel, support_kernel
from ._householder import FacetRows, householder_facets
from ._kernels import (
    facet_directions,
    facets_kernel,
    fallback_batch,
    scan_margins,
    signed_distance_kernel,
)
from ._vertices import vertices
from ._zonotope import DEFAULT_RTOL, DEFAULT_TOL, Facets

__all__ = [
    "DEFAULT_RTOL",
    "DEFAULT_TOL",
    "Directions",
    "FacetArrays",
    "FacetRows",
    "Facets",
    "contains",
    "cross_normals",
    "directions_kernel",
    "distance_to_zonotope",
    "facet_directions",
    "fallback_batch",
    "facets",
    "facets_kernel",
    "householder_facets",
    "scan_margins",
    "signed_distance",
    "signed_distance_kernel",
    "support",
    "support_kernel",
    "vertices",
]
