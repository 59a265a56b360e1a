"""Design by gradients: a robot as a pure function of a flat parameter vector, the metrics'
gradients with respect to it, objectives over a task region and their optimisation.

A :class:`Design` names which numbers of a robot vary (its *parameter groups*) and lays
them out in one flat vector ``x (n,)``:

- ``"platform-attachments"``: every attachment on a moving link, its coordinates in the
  attachment's own frame (the link's joint frame or its centre of mass), m;
- ``"base-attachments"``: every attachment on the base (link 0), world frame, m;
- ``"force-max"``: every cable's upper force bound f_max, N. A robot with pose-dependent
  bounds (``Robot.force_bounds``, a function of q) varies one scale factor s_c per cable
  instead, its upper bound becoming f_max(q) s_c (its lower bound f_min(q) kept): x0 = 1,
  the half-width relative (0.2: s_c in [0.8, 1.2]), s_c >= :data:`MIN_SCALE`. A scale
  factor is the natural number to vary there: the bound's shape in q is the actuator's
  (a motor's torque curve, a winch's speed limit), its size is the choice of motor. The
  scaled bound is max(f_max(q) s_c, f_min(q)): the box of s_c cannot see q, and an
  inverted force range, f_max < f_min, would read as the range [f_max, f_min] in the
  support functions; clamped, the cable holds f_min there (and s_c has no gradient);
- ``"masses"``: every link's mass, kg (its inertia is kept: vary ``"inertias"`` too);
- ``"inertias"``: every link's three principal moments of inertia about its centre of
  mass, kg m^2, the principal axes held fixed: for a diagonal tensor (the usual CAD or
  URDF output) the link's own axes, entries Ixx, Iyy, Izz; otherwise the original
  tensor's eigenvectors, entries I1 <= I2 <= I3 at x0, ``I = R diag(I1, I2, I3) R^T``.
  A designer changes how mass is spread, not which way the body's axes point, and the
  three moments are what a valid tensor constrains simply: each >= 0 (the box keeps
  positive ones >= 1e-3 of their start, zero ones >= 0) and each at most the sum of the
  other two (the triangle inequality, which :class:`cablecap.Link` checks). No box can
  keep the triangle inequality (the paper's planar rods, Ixx = Iyy = 1/12, Izz = 0, sit
  on it), so :meth:`Design.robot_at` refuses a vector that breaks it (``InputError``) and
  :func:`optimize` adds it as linear constraints (SLSQP). A planar robot's links turn
  about one axis only, so only that moment (Iyy for ``R_Y`` joints) moves its metrics;
  the others vary for the constraint's sake (raising Iyy of a rod needs Izz raised);
- ``"frame-scale"``: one scalar s multiplying every base (link 0) attachment about the
  world origin, the "how big should the frame be" question with its proportions kept
  (vary ``"base-attachments"`` for the shape; with both, the moved points are scaled).
  x0 = 1, the half-width relative (0.2: s in [0.8, 1.2]), s >= :data:`MIN_SCALE`.
  Springs' base anchors scale with the frame; a robot with pulleys is refused (the
  engine holds a pulley's location as a constant, so it could not scale with a gradient).

Attachments vary on :attr:`Design.axes` only: all three for a spatial robot, the plane of
motion for a planar one (every joint a revolute about one common axis), so a planar design
stays planar. :meth:`Design.robot` maps a concrete ``x`` to a validated :class:`Robot`
(which :func:`cablecap.save` writes); :meth:`Design.traced` maps a traced ``x`` to a robot
whose varied numbers are JAX arrays, so the engine's kernels (which fold a robot's Python
floats as constants while tracing, :mod:`cablecap._soa`) carry them as variables and
``jax.grad`` runs through the dynamics and the facets. Robots with fixed numbers keep
compiling exactly as before: only the varied entries are traced.

Gradients. Every metric here is a minimum over facets (SEACM, eq. 9: the signed distance of
the origin to the facets of A_a(q, 0); the capacity margin, eq. 5; the wrench-closure
margin) or over eigenvalues (kappa, eq. 22). With ``temperature=None`` a metric is the
exact minimum and its gradient the active facet's, correct wherever the minimum is unique.
With a temperature T > 0 the minimum over values v_1..v_K becomes the soft-min

    softmin_T(v) = -T log sum_k exp(-v_k / T),    min(v) - T log K <= softmin_T(v) <= min(v),

a smooth surrogate whose gradient is the softmax(-v/T)-weighted mean of the facets'
gradients: at a tie it tends, as T -> 0, to a convex combination of the tied facets'
gradients, an element of the (Clarke) subdifferential. Its bias is one-sided: it
underestimates the minimum by at most T log K (K the number of valid facets, times the
number of poses for a worst case over a region), and by about T log k when k values tie.

Objectives over a region of poses (:func:`objective`): the worst-case SEACM (a soft-min
over poses and facets), the mean SEACM (mean of the per-pose soft-min), the fraction of
poses with SEACM >= a threshold (smoothed by a logistic function of width T: the hard
fraction's gradient is zero almost everywhere) and the static-workspace fraction (threshold
0, eq. 18). Every objective reports its hard value beside the surrogate.

Optimiser (:func:`optimize`): SciPy's L-BFGS-B on the surrogate, its gradient by JAX, the
parameter boxes as bounds, the temperature lowered in stages (each stage warm-started);
with constraints, which L-BFGS-B cannot take, SciPy's SLSQP: a force budget
(``sum f_max <= budget``, linear), the principal moments' triangle inequality (linear) and
a minimum cable length (``min_cable_length``: per cable, its shortest length over the
region >= the minimum, the lengths by :func:`cablecap.multibody.cable_jacobian` through
the traced robot, their Jacobian by JAX). Asking for a minimum length switches to SLSQP
rather than refusing: the constraint is the point of asking, and SLSQP on the same
surrogate and gradients is the same method with constraints. The design kept is the
evaluated one with the best *hard* objective among those meeting every constraint. Why
not optax: a design has tens of parameters and each evaluation is a pass over the whole
region, so evaluations are what costs; a quasi-Newton method with a line search needs far
fewer of them than a first-order optax optimiser, takes the boxes as bounds (optax would
need a projection) and has no learning rate to tune per robot and objective; SciPy is
already a dependency.

The implementation is split by seam: the design and its parameter vector (``_params``),
the differentiable per-pose kernels (``_kernels``), the region objectives (``_objective``)
and the optimiser (``_optimize``).
"""

from __future__ import annotations

from .._design_space import GROUPS, OBJECTIVES, ObjectiveName
from ._kernels import METRICS, REGION_CHUNK, facets, metric
from ._objective import RegionObjective, objective, reduce_objective
from ._optimize import FEASIBILITY_RTOL, DesignResult, Step, default_temperatures, optimize
from ._params import INERTIA_RTOL, MIN_SCALE, Design, ScaledForceBounds, design

__all__ = [
    "FEASIBILITY_RTOL",
    "GROUPS",
    "INERTIA_RTOL",
    "METRICS",
    "MIN_SCALE",
    "OBJECTIVES",
    "REGION_CHUNK",
    "Design",
    "DesignResult",
    "ObjectiveName",
    "RegionObjective",
    "ScaledForceBounds",
    "Step",
    "default_temperatures",
    "design",
    "facets",
    "metric",
    "objective",
    "optimize",
    "reduce_objective",
]
