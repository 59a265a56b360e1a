"""Joint types with an axis of their own (R_AXIS, P_AXIS) against independent constructions.

The rotation about a general axis is scipy's rotation vector ``q n`` (``n`` the unit
axis); the translation along it is ``q n``. The dynamics of robots on these joints are
checked against pinocchio's unaligned joints in ``test_dynamics.py``.
"""

from __future__ import annotations

import jax
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cablecap import Link, ModelError
from cablecap.joints import JOINT_TYPES, joint_type


def _dense(entries: object, batch: int) -> np.ndarray:
    """A nested list of entries (arrays over the batch, or float constants) as an array
    of shape ``(batch, *nesting)``."""
    if isinstance(entries, list):
        return np.stack([_dense(e, batch) for e in entries], axis=1)
    return np.broadcast_to(np.asarray(entries, dtype=float), (batch,))


def _angles(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, n)


@pytest.mark.parametrize(
    "axis", [(0.42, -0.7, 1.12), (1e-3, 0.0, -2e-3), (-3.0, 4.0, 12.0), (0.0, 0.0, 1.0)]
)
def test_r_axis_is_the_rotation_vector_q_n(axis: tuple[float, float, float]) -> None:
    q = _angles(16, 1)
    unit = np.asarray(axis) / np.linalg.norm(axis)
    with jax.enable_x64(True):
        rot, p = joint_type("R_AXIS", axis).transform([jax.numpy.asarray(q)])
        got = _dense(rot, len(q))
    want = Rotation.from_rotvec(q[:, None] * unit).as_matrix()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
    assert p == [0.0, 0.0, 0.0]


def test_p_axis_translates_q_along_the_unit_axis() -> None:
    axis = (1.0, 2.0, -0.5)
    q = np.random.default_rng(2).uniform(-2, 2, 8)
    with jax.enable_x64(True):
        rot, p = joint_type("P_AXIS", axis).transform([jax.numpy.asarray(q)])
        got = _dense(p, len(q))
    unit = np.asarray(axis) / np.sqrt(1 + 4 + 0.25)
    np.testing.assert_allclose(got, q[:, None] * unit, rtol=0, atol=1e-15)
    assert rot == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    assert JOINT_TYPES["P_AXIS"].units == ("m",) and JOINT_TYPES["R_AXIS"].units == ("rad",)
    assert JOINT_TYPES["P_AXIS"].periodic == (False,)
    assert JOINT_TYPES["R_AXIS"].periodic == (True,)


@pytest.mark.parametrize(
    ("name", "axis"), [("R_X", (2, 0, 0)), ("R_Y", (0, 5, 0)), ("R_Z", (0, 0, 1))]
)
def test_coordinate_axis_folds_to_the_aligned_joint(name: str, axis: tuple) -> None:
    """About a coordinate axis the entries are R_X's / R_Y's / R_Z's: the same constants
    (structural 0s and 1s, which cost nothing downstream) and the same values."""
    q = _angles(5, 3)
    with jax.enable_x64(True):
        general, _ = joint_type("R_AXIS", axis).transform([jax.numpy.asarray(q)])
        aligned, _ = JOINT_TYPES[name].transform([jax.numpy.asarray(q)])
        for row_g, row_a in zip(general, aligned, strict=True):
            for g, a in zip(row_g, row_a, strict=True):
                assert isinstance(g, float) == isinstance(a, float)
                if isinstance(a, float):
                    assert g == a
                else:
                    np.testing.assert_allclose(g, a, rtol=0, atol=1e-15)


def test_axis_is_kept_as_given_and_normalized_where_used() -> None:
    lk = Link("l", "R_AXIS", axis=(0.0, 3.0, 4.0))
    assert lk.axis == (0.0, 3.0, 4.0)
    assert lk.joint_type.axis == (0.0, 0.6, 0.8)
    assert lk.joint_type.dof == 1 and lk.joint_type.coordinates == ("q",)


@pytest.mark.parametrize(
    ("joint", "axis", "needle"),
    [
        ("R_AXIS", None, "'R_AXIS' needs an axis"),
        ("P_AXIS", None, "'P_AXIS' needs an axis"),
        ("R_Y", (0.0, 1.0, 0.0), "'R_Y' takes no axis"),
        ("R_AXIS", (0.0, 0.0, 0.0), "not all 0"),
        ("P_AXIS", (np.nan, 0.0, 1.0), "not finite"),
        ("R_AXIS", (1.0, 2.0), "expected 3 numbers"),
    ],
)
def test_bad_axis_refused_naming_the_link(joint: str, axis: object, needle: str) -> None:
    with pytest.raises(ModelError) as err:
        Link("elbow", joint, axis=axis)  # type: ignore[arg-type]
    assert "'elbow'" in str(err.value) and needle in str(err.value)


def test_transform_without_axis_refused() -> None:
    with pytest.raises(ModelError, match="no axis given"):
        JOINT_TYPES["R_AXIS"].transform([0.1])
