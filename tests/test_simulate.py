"""Forward dynamics (cablecap.simulate) and the MCS check by simulation (cablecap.validate)."""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np
import pytest
import xarray as xr

import cablecap
from cablecap import InputError, simulate
from cablecap.validate import validate_mcs
from grids import planar_grid

PLANAR = cablecap.robots.paper_planar()


def _planar_energy(q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Kinetic + potential energy of the planar robot, the potential from its geometry
    written out here (1 m, 1 kg rods, centres at 0.5 m, XZ plane, gravity -z)."""
    d = cablecap.dynamics(PLANAR, q)
    kinetic = 0.5 * np.einsum("ni,nij,nj->n", qdot, d.M, qdot)
    height = 0.5 * np.cos(q[:, 0]) + np.cos(q[:, 0]) + 0.5 * np.cos(q[:, 0] + q[:, 1])
    return kinetic + 9.81 * height


def test_energy_is_conserved_without_cable_forces() -> None:
    free = PLANAR.with_force_bounds(0.0, 0.0)
    q0 = np.array([[0.3, -0.5], [1.0, 2.0]])
    v0 = np.array([[1.0, -2.0], [0.5, 0.1]])
    traj = simulate(free, q0, v0, dt=2e-3, steps=300)
    energy = np.array([_planar_energy(traj.q[k], traj.qdot[k]) for k in range(0, 301, 30)])
    assert np.ptp(energy, axis=0).max() < 1e-6 * np.abs(energy).max()
    assert np.abs(traj.q[-1] - q0).min() > 0.05  # it really moved
    assert np.all(traj.f == 0.0)


def test_holding_a_static_pose_within_bounds() -> None:
    q0 = np.deg2rad([[0.0, 150.0]])  # SEACM 141.91 > 0: the robot can hold it
    traj = simulate(PLANAR, q0, np.zeros_like(q0), dt=1e-3, steps=50)
    np.testing.assert_allclose(traj.q[-1], q0, atol=1e-9)
    assert np.all(traj.residual < 1e-8)
    assert np.all(traj.f >= PLANAR.f_min - 1e-9) and np.all(traj.f <= PLANAR.f_max + 1e-9)


def test_an_infeasible_demand_shows_a_residual() -> None:
    q0 = np.deg2rad([[0.0, 150.0]])
    huge = lambda t, q, v: np.full_like(q, 1e4)  # noqa: E731 - far beyond the set
    traj = simulate(PLANAR, q0, np.zeros_like(q0), dt=1e-3, steps=3, desired=huge)
    assert np.all(traj.residual > 1.0)


@pytest.fixture(scope="module")
def coarse() -> xr.Dataset:
    # The paper's 1 deg grid (shared with test_metrics): on a 3 deg grid the sampled
    # neighbourhood minimum of the SEACM can overstate the continuous one, and a braking
    # manoeuvre may then fail (seen: 1 of 60).
    return planar_grid()


def test_braking_from_the_mcs_stops_in_the_neighbourhood(coarse) -> None:
    out = validate_mcs(PLANAR, coarse, samples=60, seed=1)
    assert out.samples == 60
    assert out.violations == 0
    assert out.worst_residual < 1e-6
    assert out.worst_excursion <= 1.0 + 2.0 / 100


def test_an_overstated_capability_is_caught(coarse) -> None:
    # Triple the SEACM: the MCS and the braking demand grow beyond what the cables give.
    fake = coarse.copy()
    fake["seacm"] = coarse["seacm"] * 3.0
    out = validate_mcs(PLANAR, fake, samples=60, seed=1)
    assert out.residual_violations > 0


def test_bad_input() -> None:
    with pytest.raises(InputError, match="q0"):
        simulate(PLANAR, np.zeros((1, 3)), np.zeros((1, 3)), dt=1e-3, steps=1)
    with pytest.raises(InputError, match="dt"):
        simulate(PLANAR, np.zeros((1, 2)), np.zeros((1, 2)), dt=0.0, steps=1)


def test_validate_mcs_command() -> None:
    from typer.testing import CliRunner

    import strict_json
    from cablecap.cli import app

    run = CliRunner().invoke(app, ["validate-mcs", "paper-planar", "--samples", "20", "--json"])
    assert run.exit_code == 0, run.output
    out = strict_json.loads(run.stdout)  # the progress is on standard error
    assert out["samples"] == 20 and out["violations"] == 0 and out["grid_poses"] == 129600
    bad = CliRunner().invoke(app, ["validate-mcs", "paper-planar", "--samples", "0"])
    assert bad.exit_code == 2


def test_nearby_poses_are_reached_from_the_pcw(coarse) -> None:
    from cablecap.validate import positive_controllability

    out = positive_controllability(PLANAR, coarse, samples=40, seed=2)
    assert out.samples == 40 and out.success_rate == 1.0 and out.worst_residual < 1e-6
    # Asking for more than the set holds (share close to 1 at a coarse offset) must not
    # pass silently: the residual shows it.
    fake = coarse.copy()
    fake["seacm"] = coarse["seacm"] * 50.0
    # Infeasible commands take the slow bounded least-squares path: few samples suffice.
    bad = positive_controllability(PLANAR, fake, samples=4, seed=2, steps=60)
    assert bad.success_rate < 1.0


def test_pose_dependent_force_bounds_are_the_ones_used() -> None:
    """A robot whose force bounds depend on the pose (here every cable between 20 N and a
    ceiling that grows with q1) is simulated and drawn with those bounds, not the cables'
    constants (250 N): the forces that hold a pose stay under the pose's ceiling, and Fig.
    7's set is the one the pose-dependent bounds give."""
    import jax.numpy as jnp

    from cablecap import report, sets

    def bounds(q):
        ceiling = 60.0 + 40.0 * jnp.cos(q[1])
        return jnp.full(4, 20.0), jnp.full(4, 1.0) * ceiling

    robot = dataclasses.replace(PLANAR, force_bounds=bounds)
    q = np.deg2rad([[0.0, 150.0], [10.0, 120.0]])
    ceiling = 60.0 + 40.0 * np.cos(q[:, 1])
    d = cablecap.dynamics(robot, q)
    np.testing.assert_allclose(d.f_min, 20.0)
    np.testing.assert_allclose(d.f_max, np.repeat(ceiling[:, None], 4, axis=1))
    from cablecap.tension_distribution import forces_for

    f, _ = forces_for(robot, q, np.zeros_like(q), np.zeros_like(q))
    assert np.all(f >= 20.0 - 1e-9)
    assert np.all(f <= ceiling[:, None] + 1e-9)
    m_inv = np.linalg.inv(d.M[0])
    want = sets.vertices(
        -m_inv @ d.L[0].T, np.full(4, 20.0), np.full(4, ceiling[0]), -m_inv @ d.G[0]
    )
    np.testing.assert_allclose(report._accel_vertices(robot, q[:1])[0], want, atol=1e-9)


@pytest.mark.parametrize("record", [True, False])
def test_dynamics_once_per_runge_kutta_stage(monkeypatch: pytest.MonkeyPatch, record: bool) -> None:
    """Each of the four RK stages evaluates the dynamics once (the forces at the step start
    come from the first stage), also where a demand is infeasible and forces are solved."""
    sim = importlib.import_module("cablecap.simulation")
    calls = []
    real = sim.dynamics

    def counting(robot: cablecap.Robot, q: np.ndarray) -> cablecap.Dynamics:
        calls.append(np.shape(q))
        return real(robot, q)

    monkeypatch.setattr(sim, "dynamics", counting)
    q0 = np.deg2rad([[0.0, 150.0], [30.0, 60.0]])

    def demand(t: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.tile([0.0, 1e4], (len(q), 1))  # far outside A_a: the forces are solved

    traj = simulate(PLANAR, q0, np.zeros_like(q0), 1e-3, 3, demand, record_forces=record)
    assert calls == [(2, 2)] * 12
    assert np.all(traj.residual > 0)
    assert np.isfinite(traj.f).all() == record
