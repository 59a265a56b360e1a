"""The dense form of the kernels (arrays over the coordinates, ``DENSE_DOF`` and above)
equals the unrolled one (entry by entry) on the same robots and poses.

Both forms are traced here in fresh programs with the threshold moved: 1 forces the dense
form on robots of any size, 100 the unrolled one. The long robot (9 coordinates) takes the
dense form by default; its dynamics are also checked against pinocchio and finite
differences in ``test_dynamics.py``.
"""

from __future__ import annotations

import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cablecap import _soa as s
from cablecap import metrics, sets
from test_dynamics import ROBOTS, random_q

# is_dense reads DENSE_DOF where it is defined.
kinematics = importlib.import_module("cablecap.multibody._kinematics")
dynamics = importlib.import_module("cablecap.multibody._dynamics")

#: Both forms do the same arithmetic in a different order: agreement to rounding.
RTOL = 1e-12


def _both(monkeypatch: pytest.MonkeyPatch, fn, q: np.ndarray) -> tuple[dict, dict]:
    """``fn(q (d, B)) -> dict of arrays`` in the dense form, then in the unrolled one."""
    out = []
    for threshold in (1, 100):
        monkeypatch.setattr(kinematics, "DENSE_DOF", threshold)
        with jax.enable_x64(True):
            res = jax.jit(fn)(jnp.asarray(q.T))
            out.append({k: np.asarray(v) for k, v in res.items()})
    return out[0], out[1]


def _close(dense: dict, unrolled: dict) -> None:
    assert dense.keys() == unrolled.keys()
    for key in dense:
        scale = np.abs(unrolled[key]).max()
        assert scale > 0 or key == "f_min", key  # something to compare
        atol = RTOL * scale
        np.testing.assert_allclose(dense[key], unrolled[key], rtol=0, atol=atol, err_msg=key)


@pytest.mark.parametrize("name", ["chain"])
def test_dynamics_dense_equals_unrolled(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = ROBOTS[name]()
    q = random_q(robot, np.random.default_rng(11), 3)
    dense, unrolled = _both(monkeypatch, lambda x: dynamics._dynamics_last(robot, x), q)
    _close(dense, unrolled)


@pytest.mark.parametrize("name", ["chain"])
def test_acceleration_set_and_kappa_dense_equal_unrolled(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    robot = ROBOTS[name]()
    rng = np.random.default_rng(12)
    q = random_q(robot, rng, 3)
    qdot = jnp.asarray(rng.normal(size=q.shape).T)

    def terms(x):
        like = x[0]
        gens, lo, hi, centre, low, grav, _, _ = metrics.accel_set(robot, x)
        moving = metrics.accel_set(robot, x, qdot)
        return {
            "gens": s.stack_mat(gens, like),
            "hi": jnp.stack(hi),
            "centre": s.stack(centre, like),
            "centre_moving": s.stack(moving[3], like),
            "low": s.stack_mat(low, like),
            "grav": s.stack(grav, like),
            "kappa": metrics.kappa_kernel(robot, x, s.cho_inverse(low)),
        }

    dense, unrolled = _both(monkeypatch, terms, q)
    _close(dense, unrolled)


def test_set_metrics_dense_equal_unrolled(monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole metrics kernel in both forms on the planar robot (m = 4 > d + 1 = 3: the
    dense form certifies its sets by LAPACK's QR), at random poses and the two with the
    links aligned (q2 = 0, 180 deg): the same SEACM, WCW, kappa and trusted flags (flat
    sets: ``test_lapack_certificate_equals_unrolled``)."""
    robot = ROBOTS["planar"]()
    rng = np.random.default_rng(13)
    q = np.concatenate([random_q(robot, rng, 16), np.deg2rad([[30.0, 0.0], [-60.0, 180.0]])])

    def kernel(x):
        out = metrics._metrics_kernel(robot, x, True, True)
        return {k: out[k] for k in ("seacm", "wcw", "kappa", "trusted")}

    dense, unrolled = _both(monkeypatch, kernel, q)
    assert unrolled["trusted"][:16].all()
    np.testing.assert_array_equal(dense.pop("trusted"), unrolled.pop("trusted"))
    np.testing.assert_array_equal(dense.pop("wcw"), unrolled.pop("wcw"))
    _close(dense, unrolled)


@pytest.mark.parametrize(("d", "m"), [(3, 6), (6, 9)])
@pytest.mark.parametrize("normalize", [True, False])
def test_lapack_certificate_equals_unrolled(d: int, m: int, normalize: bool) -> None:
    """For m > d + 1 the dense form certifies the set by LAPACK's QR (``lapack=True``):
    the same trusted flags as the unrolled QR on sets from round to flat (one direction
    squashed by 1 ... 1e-14, one exactly flat, one with a zero extent, one not finite),
    and the same lengths."""
    rng = np.random.default_rng(d)
    squash = np.logspace(0, -14, 60)
    x = rng.normal(size=(len(squash) + 3, d, m))
    x[: len(squash), -1, :] *= squash[:, None]  # flat along e_d in the limit
    x[-3, -1, :] = 0.0
    x[-2, :, 0] = 0.0
    x[-1, 0, 0] = np.nan
    got = []
    with jax.enable_x64(True):
        for lapack in (False, True):

            def cert(a, lapack=lapack):
                rows = sets.householder_facets(
                    [[a[i, j] for j in range(m)] for i in range(d)],
                    1e-10,
                    normalize=normalize,
                    lapack=lapack,
                )
                return rows.trusted, jnp.stack(rows.lengths)

            got.append([np.asarray(v) for v in jax.jit(cert)(jnp.asarray(np.moveaxis(x, 0, -1)))])
    (trusted, lengths), (trusted_lapack, lengths_lapack) = got
    assert trusted.any() and not trusted.all()
    assert not trusted[-3:].any()
    np.testing.assert_array_equal(trusted_lapack, trusted)
    np.testing.assert_array_equal(lengths_lapack, lengths)
