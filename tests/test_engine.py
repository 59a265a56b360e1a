"""The batch-last engine against the general construction, robot by robot.

``cablecap.evaluate`` runs one XLA program per robot: dynamics by jvp, M^-1 by an unrolled
Cholesky, facets of m <= d + 1 sets from one Householder QR, of m > d + 1 sets from a loop
over every (d-1)-subset, kappa's eigenvalues by Jacobi rotations. Here every number is
recomputed by the general route from the dense form of the dynamics: numpy's inverse,
the general facet kernel (all minors, an SVD for flatness) and numpy's eigvalsh, and the
two must agree to 1e-9 relative on the built-in robots and on every CASPR robot.
"""

from __future__ import annotations

import importlib
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cablecap
from cablecap import robots
from cablecap.caspr import load_caspr
from cablecap.model import Robot
from cablecap.sets import facets_kernel, signed_distance_kernel
from poses import joint_limit_poses

kinematics_module = importlib.import_module("cablecap.multibody._kinematics")
dynamics_module = importlib.import_module("cablecap.multibody._dynamics")

CASPR = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"


def _cases() -> list[object]:
    cases: list[object] = [
        pytest.param("paper-planar", id="paper-planar"),
        pytest.param("paper-spatial", id="paper-spatial"),
    ]
    if CASPR.is_dir():
        for bodies in sorted(CASPR.rglob("*_bodies.xml")):
            if "templates" not in bodies.parts:
                cases.append(pytest.param(bodies, id=str(bodies.relative_to(CASPR).parent)))
    return cases


def _robot(which: str | Path) -> Robot:
    if isinstance(which, str):
        return robots.BUILTIN[which]()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_caspr(which)


def _poses(robot: Robot, n: int, seed: int) -> np.ndarray:
    """Random poses; the spatial paper robot inside its frame, rotations up to 0.3 rad."""
    if robot.name == "paper-spatial":
        rng = np.random.default_rng(seed)
        return np.concatenate(
            [rng.uniform(0.2, 0.8, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))], axis=1
        )
    return joint_limit_poses(robot, n, seed)


def _dense_dynamics(robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """M, G, N, L and the force bounds at poses ``q (n, d)`` in the dense form of the
    dynamics (arrays over the coordinates, einsums; ``test_dense.py`` holds it to the
    unrolled form, ``test_dynamics.py`` to pinocchio), batch first. Its program is several
    times smaller than the unrolled one the engine uses: a third of the compile time."""
    with pytest.MonkeyPatch.context() as mp, jax.enable_x64(True):
        mp.setattr(kinematics_module, "DENSE_DOF", 1)
        out = jax.jit(lambda x: dynamics_module._dynamics_last(robot, x))(jnp.asarray(q.T))
        return {k: np.moveaxis(np.asarray(v), -1, 0) for k, v in out.items()}


def _general(robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """SEACM, WCW and kappa by the general route, from the dense dynamics."""
    dyn = _dense_dynamics(robot, q)
    m_inv = np.linalg.inv(dyn["M"])
    gens = -m_inv @ np.swapaxes(dyn["L"], -1, -2)
    centre = -np.einsum("nij,nj->ni", m_inv, dyn["G"])
    n, d, m = gens.shape
    lo, hi = dyn["f_min"], dyn["f_max"]
    with jax.enable_x64(True):
        normals, offsets, valid = jax.jit(facets_kernel)(gens, lo, hi, centre)
        seacm = np.asarray(signed_distance_kernel(normals, offsets, valid, jnp.zeros((n, 1, d))))[
            :, 0
        ]
        zero, one = np.zeros((n, m)), np.ones((n, m))
        _, w_offsets, _ = jax.jit(facets_kernel)(gens, zero, one, np.zeros((n, d)))
        margin = np.min(np.where(np.asarray(valid), np.asarray(w_offsets), np.inf), axis=-1)
    scale = np.max(np.linalg.norm(gens, axis=-2), axis=-1)
    p = np.einsum("nij,njab->niab", m_inv, dyn["N"])
    sig = np.max(np.abs(np.linalg.eigvalsh(p)), axis=-1)
    return {
        "seacm": seacm,
        "wcw": (margin > 1e-9 * scale).astype(float),
        "kappa": np.sqrt(np.sum(sig**2, axis=-1)),
        "size": np.sum(np.linalg.norm(gens, axis=-2) * (hi - lo), axis=-1),
    }


@pytest.mark.parametrize("which", _cases())
def test_engine_equals_the_general_construction(which: str | Path) -> None:
    robot = _robot(which)
    q = _poses(robot, 24, seed=3)
    fast = cablecap.evaluate(robot, q, ("seacm", "wcw", "kappa"))
    ref = _general(robot, q)
    ok = np.isfinite(ref["seacm"])
    assert ok.sum() >= 12, "too few poses where the set is defined"
    np.testing.assert_array_equal(np.isnan(fast["seacm"]), ~ok)
    # SEACM to 1e-9 of the set's size (the scale its rounding lives at); on-facet snapping
    # aside, the same sign.
    np.testing.assert_allclose(
        fast["seacm"][ok], ref["seacm"][ok], rtol=0, atol=1e-9 * ref["size"][ok].max()
    )
    np.testing.assert_array_equal(fast["wcw"][ok], ref["wcw"][ok])
    # kappa is exactly 0 where M is constant (the engine folds the zeros; the general route
    # leaves rounding of ~1e-17): an absolute floor far below any physical value.
    np.testing.assert_allclose(fast["kappa"], ref["kappa"], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 6, 9])
@pytest.mark.parametrize("scale", [1e-150, 1.0, 1e150])
def test_spectral_radius_equals_eigvalsh(n: int, scale: float) -> None:
    """The LAPACK-free spectral radius (tridiagonalization + Sturm bisection) against numpy's
    eigvalsh: random spectra, clustered ones (eigenvalues rounded to 0.1, some all zero or
    all equal), at any scale."""
    from cablecap import _soa

    rng = np.random.default_rng(n)
    b = 400
    dense = rng.normal(size=(b, n, n))
    dense = dense + np.swapaxes(dense, 1, 2)
    basis = np.linalg.qr(rng.normal(size=(b, n, n)))[0]
    spectrum = np.round(rng.normal(size=(b, n)), 1)
    spectrum[:20] = 0.0
    spectrum[20:40] = -0.7
    clustered = np.einsum("bij,bj,bkj->bik", basis, spectrum, basis)
    mats = scale * np.concatenate([dense, clustered])
    want = np.max(np.abs(np.linalg.eigvalsh(mats)), axis=-1)
    with jax.enable_x64(True):
        a = jnp.asarray(np.moveaxis(mats, 0, -1))  # (n, n, B)
        got = np.asarray(
            jax.jit(
                lambda x: _soa.spectral_radius([[x[i, j] for j in range(n)] for i in range(n)])
            )(a)
        )
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14 * scale)


def test_spectral_radius_drops_structurally_zero_coordinates() -> None:
    """Rows and columns that are the constant 0.0 (kappa's P_i along a translation) only add
    the eigenvalue 0: the radius of the rest, against eigvalsh of the whole matrix, with the
    zero coordinates interleaved and with a negative dominant eigenvalue."""
    from cablecap import _soa

    rng = np.random.default_rng(7)
    b, n, live = 300, 6, [1, 3, 4]
    block = rng.normal(size=(b, 3, 3))
    block = block + np.swapaxes(block, 1, 2)
    block[:100] -= 8.0 * np.eye(3)  # dominant eigenvalue negative
    full = np.zeros((b, n, n))
    full[:, np.ix_(live, live)[0], np.ix_(live, live)[1]] = block
    want = np.max(np.abs(np.linalg.eigvalsh(full)), axis=-1)
    with jax.enable_x64(True):
        arr = jnp.asarray(np.moveaxis(block, 0, -1))  # (3, 3, B)

        def radius(x: jax.Array) -> jax.Array:
            pos = {c: k for k, c in enumerate(live)}
            mat = [
                [x[pos[i], pos[j]] if i in pos and j in pos else 0.0 for j in range(n)]
                for i in range(n)
            ]
            return _soa.spectral_radius(mat)

        got = np.asarray(jax.jit(radius)(arr))
    np.testing.assert_allclose(got, want, rtol=1e-14)


@pytest.mark.parametrize("factor", [1e-200, 1e200])
def test_sets_of_extreme_scale_fall_back_to_the_normalized_kernel(factor: float) -> None:
    """Without gravity, SEACM scales with the force bounds. Scaled by 1e-200 or 1e200 the
    hot path's unnormalized QR would underflow or overflow its squares: those sets come
    back untrusted and the general kernel (which normalizes) decides them, so SEACM and
    WCW are the unscaled robot's, scaled."""
    robot = cablecap.robots.paper_spatial().with_gravity([0.0, 0.0, 0.0])
    q = np.array([[0.5, 0.5, 0.5, 0.0, 0.0, 0.0], [0.4, 0.55, 0.6, 0.0, 0.0, 0.0]])
    base = cablecap.evaluate(robot, q, ("seacm", "wcw"))
    lo, hi = robot.f_min, robot.f_max
    scaled = cablecap.evaluate(
        robot.with_force_bounds(lo * factor, hi * factor), q, ("seacm", "wcw")
    )
    np.testing.assert_allclose(scaled["seacm"] / factor, base["seacm"], rtol=1e-9)
    np.testing.assert_array_equal(scaled["wcw"], base["wcw"])
    assert np.all(base["seacm"] > 0)
