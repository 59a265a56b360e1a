"""The polished braking speed (``braking_speed(..., polish=True)``) against an independent
computation, to 1e-6 relative, on both paper robots.

The reference integrates the maximum-deceleration ODE dx/ds = 2 sdd_min(s, x), x = sd^2,
with scipy's ``solve_ivp`` (RK45, tight tolerances, small steps), sdd_min from one LP per
evaluation over the cable forces themselves (``scipy.optimize.linprog``, HiGHS: no facets,
no phase-plane rows), and asks whether the curve comes to rest at a pose the robot can
hold. The speed v is the threshold of that test; the check is the bracket a bisection
would end in: the curve from (1 - 1e-6) v rests, the one from (1 + 1e-6) v does not.
The lines are chosen where the threshold is not the limit curve at the start (an LP
gives it: there the certificate is exact already) and the stop is well inside the bounds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

import cablecap
from cablecap import robots

REL = 1e-6


class _Infeasible(Exception):
    """No forces within bounds give the state's wrench."""


def _lp(robot, q, u, x, objective, sdd=(None, None)):
    """min ``objective . (sdd, f)`` s.t. M u sdd + C x + G = -L^T f, f in bounds, sdd in
    ``sdd``, at the pose q with qdot = sqrt(x) u; the optimal (sdd, f), or _Infeasible."""
    dyn = cablecap.dynamics(robot, q)
    coriolis = np.einsum("j,ijk,k->i", u, dyn.N, u)
    a_eq = np.column_stack([dyn.M @ u, dyn.L.T])
    b_eq = -(coriolis * x + dyn.G)
    bounds = [sdd] + list(zip(dyn.f_min, dyn.f_max, strict=True))
    got = linprog(objective, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if got.status != 0:
        raise _Infeasible
    return got.x


def _limit_speed(robot, q, u):
    """The largest speed at which the pose q can be passed along u at all: max x over
    (sdd, x, f) with M u sdd + C x + L^T f = -G (an LP)."""
    dyn = cablecap.dynamics(robot, q)
    coriolis = np.einsum("j,ijk,k->i", u, dyn.N, u)
    m = dyn.L.shape[0]
    a_eq = np.column_stack([dyn.M @ u, coriolis, dyn.L.T])
    bounds = [(None, None), (0, None)] + list(zip(dyn.f_min, dyn.f_max, strict=True))
    c = np.zeros(2 + m)
    c[1] = -1.0
    got = linprog(c, A_eq=a_eq, b_eq=-dyn.G, bounds=bounds, method="highs")
    return np.inf if got.status == 3 else float(np.sqrt(got.x[1]))


def _comes_to_rest(robot, q0, u, v, horizon):
    """Whether the maximum-deceleration curve from speed v rests at a held pose within
    ``horizon``, and where."""
    m = robot.n_cables
    objective = np.zeros(1 + m)
    objective[0] = 1.0

    def slope(s, y):
        return [2.0 * _lp(robot, q0 + s * u, u, max(y[0], 0.0), objective)[0]]

    def rest(s, y):
        return y[0]

    rest.terminal, rest.direction = True, -1
    try:
        sol = solve_ivp(
            slope,
            (0.0, horizon),
            [v**2],
            method="RK45",
            rtol=1e-11,
            atol=1e-12 * v**2,
            max_step=horizon / 800,
            events=rest,
        )
    except _Infeasible:
        return False, None
    if not sol.t_events[0].size:
        return False, None
    s_end = float(sol.t_events[0][0])
    try:
        _lp(robot, q0 + s_end * u, u, 0.0, np.zeros(1 + m), sdd=(0.0, 0.0))  # held at rest
    except _Infeasible:
        return False, s_end
    return True, s_end


@pytest.mark.parametrize(
    ("robot", "q", "u"),
    [
        (robots.paper_planar(), np.deg2rad([0.0, 150.0]), [1.0, 0.0]),
        (robots.paper_spatial(), [0.5, 0.5, 0.5, 0.0, 0.0, 0.0], [1.0, 0, 0, 0, 0, 0]),
    ],
    ids=["planar", "spatial"],
)
def test_polished_speed_is_the_max_deceleration_threshold(robot, q, u):
    q, u = np.asarray(q, float), np.asarray(u, float)
    got = cablecap.braking_speed(robot, q, u[None], polish=True)
    v, dist = float(got.speed[0]), float(got.distance[0])
    assert got.polished is not None and got.polished[0]
    # Not the limit curve at the start, and the stop far from the bounds.
    assert v < (1 - 1e-4) * _limit_speed(robot, q, u)
    assert 0 < dist
    below, s_below = _comes_to_rest(robot, q, u, (1 - REL) * v, 3 * dist)
    above, _ = _comes_to_rest(robot, q, u, (1 + REL) * v, 3 * dist)
    assert below and not above
    # The stop moves fast with the speed near the threshold.
    assert s_below == pytest.approx(dist, rel=5e-3)
    # The certificate without the polish is below it, at first order in the step.
    plain = cablecap.braking_speed(robot, q, u[None])
    assert plain.polished is None
    assert 0.9 * v < plain.speed[0] <= v * (1 + 1e-9)


def test_polish_keeps_zero_outside_the_static_workspace():
    robot = robots.paper_planar()
    q = np.array([0.3, 1.2])  # outside SW (G not in W)
    got = cablecap.braking_speed(robot, q, 4, polish=True)
    assert np.all(got.speed == 0) and not np.any(got.polished)
