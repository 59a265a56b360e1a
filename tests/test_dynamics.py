"""Dynamics terms M, G, N, L checked against independent oracles.

- Pinocchio (a hand-built equivalent model) for M, G and C(q, qdot) = qdot^T N qdot, and
  pinocchio's forward kinematics for the cable lengths.
- Central finite differences for L = d(lengths)/dq and dM/dq.
- jax.jacfwd vs jax.jacrev, structural identities of the Christoffel symbols.
- Batched results vs single-pose kernels, zero-length cables, bad input.
- The projected Newton-Euler wrench (``inverse_dynamics``) against M qdd + C + G, the cable
  rows from the frames' derivatives against L, ``cable_lengths`` against the lengths and
  a numpy computation of the anchor-to-attachment distances.
- Energy conservation of the unforced planar robot (G and N together).

Everything runs in float64 with seeded randomness.
"""

from __future__ import annotations

import functools
import importlib
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pinocchio as pin
import pytest

import cablecap
import cablecap._batch as _batch
from cablecap import Attachment, Cable, Link, Robot, _soa
from cablecap.caspr import load_caspr
from cablecap.multibody import cable_lengths
from cablecap.multibody._dynamics import _dynamics_last
from cablecap.robots import paper_planar, paper_spatial
from test_pulleys import four_pulley_robot
from test_springs import robots as spring_robots

dynamics_module = importlib.import_module("cablecap.multibody")
# is_dense reads DENSE_DOF where it is defined.
kinematics_module = importlib.import_module("cablecap.multibody._kinematics")

pytestmark = pytest.mark.usefixtures("one_pose_per_compiled_call")


# --------------------------------------------------------------------------------------
# Robots
# --------------------------------------------------------------------------------------


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation (QR of a Gaussian matrix)."""
    qm, rm = np.linalg.qr(rng.normal(size=(3, 3)))
    qm = qm * np.sign(np.diag(rm))
    if np.linalg.det(qm) < 0:
        qm[:, 0] = -qm[:, 0]
    return qm


def _inertia(rng: np.random.Generator, moments: tuple[float, float, float]) -> tuple:
    """A non-diagonal physical inertia with the given principal moments."""
    r = _rotation(rng)
    mat = r @ np.diag(moments) @ r.T
    mat = 0.5 * (mat + mat.T)
    return tuple(tuple(float(v) for v in row) for row in mat)


def chain_robot() -> Robot:
    """A 3-D 2-link chain: S_EULER_XYZ link, U_XY link at an offset on it, tilted gravity."""
    rng = np.random.default_rng(20240611)
    links = (
        Link(
            "upper",
            "S_EULER_XYZ",
            parent=0,
            location=(0.1, -0.2, 0.3),
            mass=2.0,
            com=(0.05, 0.1, 0.4),
            inertia=_inertia(rng, (0.03, 0.05, 0.07)),
        ),
        Link(
            "lower",
            "U_XY",
            parent=1,
            location=(0.2, 0.1, 0.8),
            mass=1.3,
            com=(-0.1, 0.05, 0.3),
            inertia=_inertia(rng, (0.02, 0.025, 0.04)),
        ),
    )
    cables = (
        Cable("direct 1", (Attachment(0, (1.0, 0.0, 0.0)), Attachment(1, (0.1, 0.0, 0.5)))),
        Cable(
            "direct 2",
            (Attachment(0, (-1.0, 0.5, 2.0)), Attachment(2, (0.0, 0.1, 0.1), reference="com")),
        ),
        Cable(
            "multi 3",
            (
                Attachment(0, (0.5, 0.5, -0.2)),
                Attachment(1, (0.1, 0.1, 0.5)),
                Attachment(2, (0.0, 0.05, 0.4), reference="com"),
            ),
        ),
        Cable(
            "multi 4",
            (
                Attachment(0, (-0.8, -0.6, 0.1)),
                Attachment(1, (-0.1, 0.0, 0.2), reference="com"),
                Attachment(1, (0.0, -0.1, 0.7)),
                Attachment(2, (0.05, 0.0, 0.5)),
                Attachment(0, (0.3, -1.0, 2.5)),
            ),
        ),
    )
    return Robot("chain", links, cables, gravity=(1.2, -2.5, -9.3))


def axis_robot() -> Robot:
    """A 3-D 3-link chain on joints with axes of their own: R_AXIS about a skew axis of
    length 1.4 (normalized where used), P_AXIS along another skew axis, and R_AXIS about
    the y axis scaled by 3 (whose entries fold to R_Y's 0s and 1s); tilted gravity."""
    rng = np.random.default_rng(20261215)
    links = (
        Link(
            "turn",
            "R_AXIS",
            location=(0.1, -0.2, 0.3),
            mass=1.7,
            com=(0.05, 0.1, 0.4),
            inertia=_inertia(rng, (0.03, 0.05, 0.07)),
            axis=(0.42, -0.7, 1.12),
        ),
        Link(
            "slide",
            "P_AXIS",
            parent=1,
            location=(0.2, 0.1, 0.8),
            mass=0.9,
            com=(-0.1, 0.05, 0.2),
            inertia=_inertia(rng, (0.02, 0.025, 0.04)),
            axis=(1.0, 2.0, -0.5),
        ),
        Link(
            "wrist",
            "R_AXIS",
            parent=2,
            location=(0.0, 0.3, 0.1),
            mass=0.6,
            com=(0.1, 0.0, 0.25),
            inertia=_inertia(rng, (0.01, 0.012, 0.015)),
            axis=(0.0, 3.0, 0.0),
        ),
    )
    cables = (
        Cable("a", (Attachment(0, (1.0, 0.0, 0.0)), Attachment(1, (0.1, 0.0, 0.5)))),
        Cable("b", (Attachment(0, (-1.0, 0.5, 2.0)), Attachment(2, (0.0, 0.1, 0.1), "com"))),
        Cable(
            "c",
            (
                Attachment(0, (0.5, 0.5, -0.2)),
                Attachment(2, (0.1, 0.1, 0.2)),
                Attachment(3, (0.0, 0.05, 0.4), reference="com"),
            ),
        ),
        Cable("d", (Attachment(0, (-0.8, -0.6, 0.1)), Attachment(3, (0.05, 0.0, 0.5)))),
    )
    return Robot("axes", links, cables, gravity=(0.8, 1.5, -9.6))


def long_robot() -> Robot:
    """A 3-D 5-link chain of 9 coordinates, above ``DENSE_DOF``: its dynamics take the
    dense form (arrays over the coordinates). S_EULER_XYZ, U_XY, R_AXIS, P_AXIS and R_Z,
    non-diagonal inertias, cables spanning several links, tilted gravity."""
    rng = np.random.default_rng(20261216)
    joints = [("S_EULER_XYZ", None), ("U_XY", None), ("R_AXIS", (0.3, -0.5, 0.8))]
    joints += [("P_AXIS", (1.0, 0.4, -0.2)), ("R_Z", None)]
    links = tuple(
        Link(
            f"link {k}",
            jt,
            parent=k,
            location=tuple(float(v) for v in rng.uniform(-0.3, 0.3, 3)),
            mass=float(rng.uniform(0.5, 2.0)),
            com=tuple(float(v) for v in rng.uniform(-0.1, 0.2, 3)),
            inertia=_inertia(rng, tuple(float(v) for v in rng.uniform(0.02, 0.03, 3))),
            axis=axis,
        )
        for k, (jt, axis) in enumerate(joints)
    )
    cables = []
    for c in range(12):
        base = Attachment(0, tuple(float(v) for v in rng.uniform(-1.5, 1.5, 3)))
        on = [1 + c % 5] if c < 8 else [1 + c % 5, 5]
        pts = [Attachment(k, tuple(float(v) for v in rng.uniform(-0.1, 0.1, 3))) for k in on]
        cables.append(Cable(f"c{c}", (base, *pts)))
    return Robot("long", links, tuple(cables), gravity=(0.4, -0.9, -9.7))


ROBOTS = {
    "planar": paper_planar,
    "chain": chain_robot,
    "spatial": paper_spatial,
    "axes": axis_robot,
    "long": long_robot,
}


def random_q(robot: Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    """n random poses: translations in the unit cube's middle, angles in [-1.2, 1.2]."""
    q = np.empty((n, robot.dof))
    for j, unit in enumerate(robot.units):
        q[:, j] = rng.uniform(0.3, 0.7, n) if unit == "m" else rng.uniform(-1.2, 1.2, n)
    return q


# --------------------------------------------------------------------------------------
# Pinocchio oracle, built by hand: one 1-dof pinocchio joint per coordinate.
# --------------------------------------------------------------------------------------

#: CASPR joint type -> chain of pinocchio 1-dof joints (same place, moving axes).
PIN_JOINTS = {
    "R_X": ("RX",),
    "R_Y": ("RY",),
    "R_Z": ("RZ",),
    "U_XY": ("RX", "RY"),
    "S_EULER_XYZ": ("RX", "RY", "RZ"),
    "SPATIAL_EULER_XYZ": ("PX", "PY", "PZ", "RX", "RY", "RZ"),
}

PIN_MODELS = {
    "RX": pin.JointModelRX,
    "RY": pin.JointModelRY,
    "RZ": pin.JointModelRZ,
    "PX": pin.JointModelPX,
    "PY": pin.JointModelPY,
    "PZ": pin.JointModelPZ,
}


def _pin_joints(lk: Link) -> list[object]:
    """The chain of pinocchio 1-dof joint models for one cablecap link. A joint with an
    axis of its own becomes pinocchio's unaligned joint about / along that axis, made
    unit here (cablecap normalizes it where it is used; pinocchio expects a unit axis)."""
    if lk.joint in ("R_AXIS", "P_AXIS"):
        assert lk.axis is not None
        axis = np.asarray(lk.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        if lk.joint == "R_AXIS":
            return [pin.JointModelRevoluteUnaligned(axis)]
        return [pin.JointModelPrismaticUnaligned(axis)]
    return [PIN_MODELS[jname]() for jname in PIN_JOINTS[lk.joint]]


def pinocchio_model(robot: Robot) -> tuple[pin.Model, list[int]]:
    """The equivalent pinocchio model and, per cablecap link (0 = base), its pinocchio joint
    id (the last joint of its chain, which carries the body)."""
    model = pin.Model()
    last = [0]  # pinocchio joint carrying cablecap link k; 0 = universe
    for lk in robot.links:
        parent = last[lk.parent]
        placement = pin.SE3(np.eye(3), np.asarray(lk.location, dtype=float))
        for k, joint in enumerate(_pin_joints(lk)):
            parent = model.addJoint(
                parent,
                joint,
                placement if k == 0 else pin.SE3.Identity(),
                f"{lk.name}/{k}",
            )
        inertia = pin.Inertia(lk.mass, np.asarray(lk.com), np.asarray(lk.inertia))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
        last.append(parent)
    model.gravity.linear = np.asarray(robot.gravity, dtype=float)
    model.gravity.angular = np.zeros(3)
    return model, last


def pinocchio_lengths(robot: Robot, model: pin.Model, last: list[int], q: np.ndarray):
    """Cable lengths from pinocchio's forward kinematics (attachments placed by hand)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    out = []
    for cable in robot.cables:
        pts = []
        for a in cable.attachments:
            loc = np.asarray(a.location, dtype=float)
            if a.link == 0:
                pts.append(loc)
                continue
            if a.reference == "com":
                loc = loc + np.asarray(robot.links[a.link - 1].com)
            pts.append(data.oMi[last[a.link]].act(loc))
        out.append(sum(np.linalg.norm(b - a) for a, b in zip(pts, pts[1:], strict=False)))
    return np.array(out)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_pinocchio_oracle(name: str) -> None:
    robot = ROBOTS[name]()
    model, last = pinocchio_model(robot)
    assert model.nq == model.nv == robot.dof
    rng = np.random.default_rng(1)
    n = 6
    q = random_q(robot, rng, n)
    qdot = rng.normal(size=(n, robot.dof))
    dyn = cablecap.dynamics(robot, q)
    coriolis = dyn.coriolis(qdot)
    data = model.createData()
    for k in range(n):
        m_pin = pin.crba(model, data, q[k]).copy()
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T
        g_pin = pin.computeGeneralizedGravity(model, data, q[k]).copy()
        c_pin = pin.rnea(model, data, q[k], qdot[k], np.zeros(robot.dof)) - g_pin
        np.testing.assert_allclose(dyn.M[k], m_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(dyn.G[k], g_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(coriolis[k], c_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(
            dyn.lengths[k], pinocchio_lengths(robot, model, last, q[k]), rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("name", ["chain", "axes"])
def test_pinocchio_oracle_is_not_vacuous(name: str) -> None:
    """The chain robots' terms are genuinely coupled: off-diagonal M, non-zero C and G
    in every coordinate, so the comparisons above test something."""
    robot = ROBOTS[name]()
    rng = np.random.default_rng(2)
    q = random_q(robot, rng, 1)[0]
    dyn = cablecap.dynamics(robot, q)
    assert np.abs(dyn.M[~np.eye(robot.dof, dtype=bool)]).max() > 1e-2
    assert np.all(np.abs(dyn.G) > 1e-3)
    assert np.all(np.abs(dyn.coriolis(rng.normal(size=robot.dof))) > 1e-4)


# --------------------------------------------------------------------------------------
# Cable Jacobian vs finite differences
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_cable_jacobian_matches_finite_differences(name: str) -> None:
    robot = ROBOTS[name]()
    d, h = robot.dof, 1e-6
    rng = np.random.default_rng(3)
    for q in random_q(robot, rng, 4):
        steps = np.concatenate([q + h * np.eye(d), q - h * np.eye(d)])  # (2d, d)
        lengths = cablecap.dynamics(robot, steps).lengths
        fd = ((lengths[:d] - lengths[d:]) / (2 * h)).T  # (m, d)
        jac = cablecap.dynamics(robot, q).L
        assert jac.shape == (robot.n_cables, d)
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-7)


# --------------------------------------------------------------------------------------
# Single-pose reference: the kernels themselves, jitted (no vmap), once per robot
# --------------------------------------------------------------------------------------


#: Robots whose dM/dq is also taken in reverse mode (a third way, against forward mode and
#: central differences): one per form of the kernels, the unrolled (the 3-DoF axis robot,
#: the cheapest) and the dense; reverse mode through the others' kernels doubles their
#: compile time and checks nothing new.
REVERSE_MODE = ("axes", "long")


@functools.cache
def single_pose_terms(name: str):
    """A jitted ``q (d,) -> dict`` of the batch-last kernel on one pose (a batch of 1) plus
    dM/dq by jacfwd and by jacrev through it; call it inside ``jax.enable_x64(True)`` with a
    float64 q."""
    robot = ROBOTS[name]()

    def mass(qq):
        return _dynamics_last(robot, qq[:, None], with_n=False)["M"][..., 0]

    def terms(q):
        out = {
            **{k: v[..., 0] for k, v in _dynamics_last(robot, q[:, None]).items()},
            "dM_fwd": jax.jacfwd(mass)(q),  # [i, j, k] = dM_ij/dq_k
        }
        if name in REVERSE_MODE:
            out["dM_rev"] = jax.jacrev(mass)(q)
        return out

    return jax.jit(terms)


def single(name: str, q: np.ndarray) -> dict[str, np.ndarray]:
    with jax.enable_x64(True):
        out = single_pose_terms(name)(jnp.asarray(q, dtype=jnp.float64))
        return {k: np.asarray(v) for k, v in out.items()}


# --------------------------------------------------------------------------------------
# dM/dq three ways, Christoffel identities
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_mass_matrix_derivative_three_ways(name: str) -> None:
    robot = ROBOTS[name]()
    d, h = robot.dof, 1e-6
    q = random_q(robot, np.random.default_rng(5), 1)[0]
    ref = single(name, q)
    fwd = ref["dM_fwd"]
    rev = ref.get("dM_rev", fwd)
    assert fwd.dtype == rev.dtype == np.float64
    assert fwd.shape == (d, d, d)
    assert np.abs(fwd).max() > 1e-3  # M really depends on q
    np.testing.assert_allclose(fwd, rev, rtol=0, atol=1e-10)
    steps = np.concatenate([q + h * np.eye(d), q - h * np.eye(d)])
    m_steps = cablecap.dynamics(robot, steps).M
    fd = np.moveaxis((m_steps[:d] - m_steps[d:]) / (2 * h), 0, -1)
    np.testing.assert_allclose(fwd, fd, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rev, fd, rtol=0, atol=1e-6)
    # N from its definition (Christoffel symbols of the first kind) with the jacobian of M
    # taken outside the kernel (jacrev's where computed).
    n_ref = 0.5 * (rev + np.swapaxes(rev, 1, 2) - np.transpose(rev, (2, 0, 1)))
    np.testing.assert_allclose(ref["N"], n_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(cablecap.dynamics(robot, q).N, ref["N"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_structural_zero_derivatives_are_zero(name: str) -> None:
    """Entries of M the engine treats as independent of q_j (the constant 0.0 derivative,
    read off JAX's symbolic zero tangents) really are: central differences at random poses
    vanish to rounding. And the analysis finds the structure there is: the spatial robot's
    M does not depend on its translations."""
    from cablecap import _soa
    from cablecap.multibody import mass_and_gravity
    from cablecap.multibody._mass import lower_entries as _lower
    from cablecap.multibody._partials import coordinate_partials as _partials

    robot = ROBOTS[name]()
    d = robot.dof
    q = random_q(robot, np.random.default_rng(11), 4)
    with jax.enable_x64(True):
        qs = list(jnp.asarray(q.T))
        _, dm = _partials(lambda x: _lower(mass_and_gravity(robot, x)[0]), qs)
    flagged = np.array([[_soa.is_zero(e) for e in row] for row in dm])  # (d, d(d+1)/2)
    lower = np.tril_indices(d)
    h = 1e-6
    for j in range(d):
        step = h * np.eye(d)[j]
        diff = (cablecap.dynamics(robot, q + step).M - cablecap.dynamics(robot, q - step).M) / (
            2 * h
        )
        tri = diff[:, lower[0], lower[1]]  # (4, d(d+1)/2)
        assert np.all(np.abs(tri[:, flagged[j]]) < 1e-8), (name, j)
    if name == "spatial":
        assert flagged[:3].all()  # dM/dx, dM/dy, dM/dz
        assert not flagged[3:].all()


@pytest.mark.parametrize("name", list(ROBOTS))
def test_christoffel_identities(name: str) -> None:
    robot = ROBOTS[name]()
    rng = np.random.default_rng(6)
    h = 1e-6
    for q in random_q(robot, rng, 3):
        qdot = rng.normal(size=robot.dof)
        dyn = cablecap.dynamics(robot, q)
        n = dyn.N
        np.testing.assert_allclose(n, np.swapaxes(n, 1, 2), rtol=0, atol=1e-12)
        # Mdot along the motion, by central differences of M along qdot.
        m_pm = cablecap.dynamics(robot, np.stack([q + h * qdot, q - h * qdot])).M
        mdot = (m_pm[0] - m_pm[1]) / (2 * h)
        c_mat = np.einsum("ijk,k->ij", n, qdot)
        np.testing.assert_allclose(mdot, c_mat + c_mat.T, rtol=0, atol=1e-6)
        skew = mdot - 2 * c_mat
        np.testing.assert_allclose(skew, -skew.T, rtol=0, atol=1e-6)
        np.testing.assert_allclose(c_mat @ qdot, dyn.coriolis(qdot), rtol=0, atol=1e-12)
        # M is symmetric positive definite at these poses.
        np.testing.assert_allclose(dyn.M, dyn.M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(dyn.M).min() > 0


# --------------------------------------------------------------------------------------
# Batched results vs single-pose kernels
# --------------------------------------------------------------------------------------

FIELDS = ("M", "G", "N", "L", "lengths")


def _shapes(robot: Robot) -> dict[str, tuple[int, ...]]:
    d, m = robot.dof, robot.n_cables
    return {"M": (d, d), "G": (d,), "N": (d, d, d), "L": (m, d), "lengths": (m,)}


# Batching does not depend on the joint types: the axis and long robots are left out (a compile
# would add ~7 s here and check nothing the other three do not).
@pytest.mark.parametrize("name", [n for n in ROBOTS if n not in ("axes", "long")])
@pytest.mark.parametrize("batch", [(), (5,), (2, 3)], ids=["scalar", "5", "2x3"])
def test_batched_equals_single_pose_loop(
    name: str, batch: tuple[int, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    # Chunks of 4 poses: (5,) and (2, 3) run as a full chunk plus a padded one.
    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 4)
    robot = ROBOTS[name]()
    d = robot.dof
    n = int(np.prod(batch, dtype=int))
    q = random_q(robot, np.random.default_rng(7), n).reshape((*batch, d))
    dyn = cablecap.dynamics(robot, q)
    shapes = _shapes(robot)
    refs = [single(name, p) for p in q.reshape((n, d))]
    for field in FIELDS:
        got = getattr(dyn, field)
        assert isinstance(got, np.ndarray)
        assert got.shape == (*batch, *shapes[field])
        assert got.dtype == np.float64
        want = np.stack([r[field] for r in refs])
        np.testing.assert_allclose(got.reshape((n, *shapes[field])), want, rtol=1e-12, atol=1e-12)


def test_batched_with_default_chunk() -> None:
    """The library's own chunk size, on a (2, 2) batch (one unpadded compiled call; 4 poses
    so that it reuses the kernel compiled for the chunk-of-4 tests above)."""
    robot = paper_planar()
    q = random_q(robot, np.random.default_rng(8), 4)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_batch, "DEFAULT_CHUNK", 8192)
        dyn = cablecap.dynamics(robot, q.reshape((2, 2, 2)))
    shapes = _shapes(robot)
    for k, p in enumerate(q):
        ref = single("planar", p)
        for field in FIELDS:
            got = getattr(dyn, field).reshape((4, *shapes[field]))[k]
            np.testing.assert_allclose(got, ref[field], rtol=1e-12, atol=1e-12)


def test_empty_batch_has_the_right_shapes() -> None:
    robot = paper_planar()
    dyn = cablecap.dynamics(robot, np.zeros((0, 2)))
    assert dyn.M.shape == (0, 2, 2)
    assert dyn.N.shape == (0, 2, 2, 2)
    assert dyn.L.shape == (0, 4, 2)
    assert dyn.lengths.shape == (0, 4)


def test_coriolis_broadcasts_over_batch() -> None:
    robot = chain_robot()
    rng = np.random.default_rng(9)
    q = random_q(robot, rng, 6).reshape((2, 3, robot.dof))
    qdot = rng.normal(size=q.shape)
    dyn = cablecap.dynamics(robot, q)
    got = dyn.coriolis(qdot)
    assert got.shape == (2, 3, robot.dof)
    for idx in np.ndindex(2, 3):
        want = np.einsum("j,ijk,k->i", qdot[idx], dyn.N[idx], qdot[idx])
        np.testing.assert_allclose(got[idx], want, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------
# Degenerate poses and bad input
# --------------------------------------------------------------------------------------


def test_zero_length_cable_is_nan_for_that_pose_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(_batch, "DEFAULT_CHUNK", 4)  # all four poses in one compiled call
    robot = paper_spatial()
    bad = np.array([0.15, 0.1, 0.95, 0.0, 0.0, 0.0])
    good = random_q(robot, np.random.default_rng(10), 3)
    q = np.stack([good[0], bad, good[1], good[2]])
    dyn = cablecap.dynamics(robot, q)  # no exception
    assert dyn.lengths[1, 0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.isnan(dyn.L[1, 0]))
    assert np.all(np.isfinite(dyn.L[1, 1:]))
    assert np.all(np.isfinite(dyn.L[[0, 2, 3]]))
    for field in ("M", "G", "N", "lengths"):
        assert np.all(np.isfinite(getattr(dyn, field))), field
    # The valid poses, and the other cables at the bad pose, are unaffected.
    for k in (0, 2, 3):
        np.testing.assert_allclose(dyn.L[k], single("spatial", q[k])["L"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(dyn.L[1, 1:], single("spatial", bad)["L"][1:], rtol=0, atol=1e-12)
    # The degenerate pose on its own: the same NaN pattern, still no exception.
    alone = cablecap.dynamics(robot, bad)
    assert np.all(np.isnan(alone.L[0]))
    assert np.all(np.isfinite(alone.L[1:]))


@pytest.mark.parametrize("name", list(ROBOTS))
def test_wrong_trailing_size_raises_input_error(name: str) -> None:
    robot = ROBOTS[name]()
    d = robot.dof
    for shape in [(d + 1,), (4, d - 1), (d, d + 2)]:
        with pytest.raises(cablecap.InputError, match=f"d = {d}"):
            cablecap.dynamics(robot, np.zeros(shape))
    with pytest.raises(cablecap.InputError, match=f"d = {d}"):
        cablecap.dynamics(robot, 0.5)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_q_raises_input_error(bad: float) -> None:
    robot = paper_planar()
    q = np.zeros((3, 2))
    q[1, 1] = bad
    with pytest.raises(cablecap.InputError, match="not finite"):
        cablecap.dynamics(robot, q)
    assert issubclass(cablecap.InputError, ValueError)


# --------------------------------------------------------------------------------------
# Energy conservation: G and N together
# --------------------------------------------------------------------------------------


def _planar_potential(q: np.ndarray, g: float = 9.81) -> float:
    """V = -sum m g . c for the planar robot, from the test's own forward kinematics:
    1 m links, 1 kg, com at 0.5 m; R_Y maps (0, 0, s) to (s sin q, 0, s cos q)."""
    q1, q2 = q
    z1 = 0.5 * np.cos(q1)
    z2 = np.cos(q1) + 0.5 * np.cos(q1 + q2)
    return g * (z1 + z2)  # gravity is (0, 0, -g), unit masses


def _planar_mass_matrix(q: np.ndarray) -> np.ndarray:
    """Closed-form M of two uniform 1 m, 1 kg rods (1/12 kg m^2 about the com)."""
    c2 = np.cos(q[1])
    i_c = 1.0 / 12.0
    m11 = (0.25 + i_c) + (1.0 + 0.25 + c2 + i_c)
    m12 = 0.25 + 0.5 * c2 + i_c
    m22 = 0.25 + i_c
    return np.array([[m11, m12], [m12, m22]])


def test_planar_closed_form_mass_matrix_and_gravity() -> None:
    robot = paper_planar()
    h = 1e-6
    for q in random_q(robot, np.random.default_rng(11), 5):
        dyn = cablecap.dynamics(robot, q)
        np.testing.assert_allclose(dyn.M, _planar_mass_matrix(q), rtol=0, atol=1e-12)
        g_fd = [
            (_planar_potential(q + h * e) - _planar_potential(q - h * e)) / (2 * h)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(dyn.G, g_fd, rtol=0, atol=1e-7)


def test_energy_is_conserved_without_cable_forces() -> None:
    robot = paper_planar()
    rng = np.random.default_rng(12)
    q, v = rng.uniform(-1.0, 1.0, 2), rng.uniform(-1.5, 1.5, 2)
    dt, steps = 2e-3, 300

    def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        dyn = cablecap.dynamics(robot, q)
        return np.linalg.solve(dyn.M, -dyn.coriolis(v) - dyn.G)

    def energy(q: np.ndarray, v: np.ndarray) -> float:
        return 0.5 * v @ _planar_mass_matrix(q) @ v + _planar_potential(q)

    e0 = energy(q, v)
    scale = 0.5 * v @ _planar_mass_matrix(q) @ v + abs(_planar_potential(q))
    qs, kinetic, drift = [q], [], []
    for _ in range(steps):
        k1q, k1v = v, accel(q, v)
        k2q, k2v = v + 0.5 * dt * k1v, accel(q + 0.5 * dt * k1q, v + 0.5 * dt * k1v)
        k3q, k3v = v + 0.5 * dt * k2v, accel(q + 0.5 * dt * k2q, v + 0.5 * dt * k2v)
        k4q, k4v = v + dt * k3v, accel(q + dt * k3q, v + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qs.append(q)
        kinetic.append(0.5 * v @ _planar_mass_matrix(q) @ v)
        drift.append(energy(q, v) - e0)
    # The motion is non-trivial: both joints move and energy changes form.
    assert np.ptp(np.array(qs), axis=0).min() > 0.05
    assert np.ptp(kinetic) > 0.05 * scale
    assert np.max(np.abs(drift)) < 1e-6 * scale


# --------------------------------------------------------------------------------------
# Inverse dynamics without M and N, cable rows from the frames' derivatives, lengths alone
# --------------------------------------------------------------------------------------

CASPR = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"
#: CASPR robots of several links (CAREX: 2 links, 4 DoF; Example_2S: two spherical links,
#: 6 DoF, 8 cables) and a single body (NIST RoboCrane), read from ../shared when present.
CASPR_ROBOTS = ("MCDM/CAREX", "examples/Example_2S", "SCDM/spatial_manipulators/NIST_ROBOCRANE")


def _caspr(name: str) -> Robot:
    folder = CASPR / name
    if not folder.is_dir():
        pytest.skip(f"{folder} is not beside the repository")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_caspr(next(folder.glob("*_bodies.xml")))


def _robot(name: str) -> Robot:
    if name in ROBOTS:
        return ROBOTS[name]()
    if name == "springs":
        return spring_robots()[0]
    if name == "pulleys":
        return four_pulley_robot()
    return _caspr(name)


#: Every robot of this file, a robot with passive springs, one with base pulleys, CASPR's.
ALL_ROBOTS = (*ROBOTS, "springs", "pulleys", *CASPR_ROBOTS)


def _fast_terms(robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array) -> dict:
    """inverse_dynamics ``(d, B)`` and cable_rows' lengths ``(m, B)`` and L ``(m, d, B)``."""
    qs = list(q)
    lengths, rows = dynamics_module.cable_rows(robot, qs)
    wrench = dynamics_module.inverse_dynamics(robot, qs, list(qd), list(qdd))
    like = qs[0]
    return {
        "wrench": _soa.stack(wrench, like),
        "lengths": _soa.stack(lengths, like),
        "L": _soa.stack_mat(rows, like),
    }


def _motions(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = random_q(robot, rng, n)
    return q, rng.normal(0.0, 1.0, q.shape), rng.normal(0.0, 2.0, q.shape)


@pytest.mark.parametrize("name", ALL_ROBOTS)
def test_inverse_dynamics_and_cable_rows_equal_the_full_dynamics(name: str) -> None:
    """At random motions (seeded), the projected Newton-Euler wrench equals M qdd + C + G
    formed the existing way (``dynamics``: M, the Christoffel symbols N, G) to 1e-10
    relative, and the cable rows from the frames' derivatives equal ``dynamics``' L and
    lengths (one forward-mode pass per segment) to rounding."""
    robot = _robot(name)
    q, qd, qdd = _motions(robot, 8, seed=31)
    dyn = cablecap.dynamics(robot, q)
    want = np.einsum("nij,nj->ni", dyn.M, qdd) + dyn.coriolis(qd) + dyn.G
    with jax.enable_x64(True):
        got = _batch.batched(robot, _fast_terms, q, qd, qdd)
    np.testing.assert_allclose(got["wrench"], want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
    np.testing.assert_allclose(got["lengths"], dyn.lengths, rtol=1e-13, atol=0)
    scale = np.nanmax(np.abs(dyn.L))
    np.testing.assert_allclose(got["L"], dyn.L, rtol=0, atol=1e-13 * scale)
    assert np.isnan(got["L"]).tolist() == np.isnan(dyn.L).tolist()


@pytest.mark.parametrize("name", ["chain", "pulleys"])
def test_inverse_dynamics_in_the_dense_form(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """With every robot in the dense form (DENSE_DOF = 1: the frames' derivatives by one
    vmapped linearization), the wrench still equals M qdd + C + G to 1e-10 relative."""
    robot = _robot(name)
    q, qd, qdd = _motions(robot, 4, seed=32)
    dyn = cablecap.dynamics(robot, q)
    want = np.einsum("nij,nj->ni", dyn.M, qdd) + dyn.coriolis(qd) + dyn.G
    monkeypatch.setattr(kinematics_module, "DENSE_DOF", 1)
    with jax.enable_x64(True):
        got = _batch.batched(robot, _dense_terms, q, qd, qdd)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def _dense_terms(robot: Robot, q: jax.Array, qd: jax.Array, qdd: jax.Array) -> jax.Array:
    """inverse_dynamics ``(d, B)`` (its own kernel: compiled with DENSE_DOF patched)."""
    wrench = dynamics_module.inverse_dynamics(robot, list(q), list(qd), list(qdd))
    return _soa.stack(wrench, q[0])


def test_a_zero_length_segment_gives_a_nan_row() -> None:
    """Cable 5 of the spatial robot has zero length at q = (0.5, 0.1, 0.05, 0, 0, 0): its
    row of L from the frames' derivatives is NaN, as ``dynamics``' is, the others finite."""
    robot = paper_spatial()
    q = np.array([[0.5, 0.1, 0.05, 0.0, 0.0, 0.0], [0.4, 0.5, 0.5, 0.1, 0.0, 0.0]])
    with jax.enable_x64(True):
        got = _batch.batched(robot, _fast_terms, q, np.zeros_like(q), np.zeros_like(q))
    want = cablecap.dynamics(robot, q).L
    assert np.isnan(got["L"][0, 4]).all() and np.isfinite(np.delete(got["L"][0], 4, 0)).all()
    np.testing.assert_allclose(got["L"], want, rtol=0, atol=1e-13)


def _euler_xyz(angles: np.ndarray) -> np.ndarray:
    """Rx(a) Ry(b) Rz(c) for angles ``(n, 3)``: ``(n, 3, 3)``, written here."""
    c, s = np.cos(angles), np.sin(angles)
    one, zero = np.ones(len(angles)), np.zeros(len(angles))
    rx = np.stack([one, zero, zero, zero, c[:, 0], -s[:, 0], zero, s[:, 0], c[:, 0]], -1)
    ry = np.stack([c[:, 1], zero, s[:, 1], zero, one, zero, -s[:, 1], zero, c[:, 1]], -1)
    rz = np.stack([c[:, 2], -s[:, 2], zero, s[:, 2], c[:, 2], zero, zero, zero, one], -1)
    return rx.reshape(-1, 3, 3) @ ry.reshape(-1, 3, 3) @ rz.reshape(-1, 3, 3)


@pytest.mark.parametrize("name", [*ROBOTS, "pulleys"])
def test_cable_lengths_equal_the_dynamics_lengths(name: str) -> None:
    """The public inverse kinematics: ``cable_lengths`` equals ``Dynamics.lengths`` (the
    pulleys' arcs included) at batch shapes (), (5,) and (2, 3); exported by the package."""
    robot = _robot(name)
    q = random_q(robot, np.random.default_rng(33), 6)
    want = cablecap.dynamics(robot, q).lengths
    np.testing.assert_allclose(cablecap.cable_lengths(robot, q), want, rtol=1e-13, atol=0)
    np.testing.assert_allclose(
        cable_lengths(robot, q.reshape(2, 3, -1)), want.reshape(2, 3, -1), rtol=1e-13, atol=0
    )
    assert cable_lengths(robot, q[0]).shape == (robot.n_cables,)
    assert cablecap.cable_lengths is cable_lengths and "cable_lengths" in cablecap.__all__


def test_cable_lengths_equal_anchor_to_attachment_distances() -> None:
    """The spatial robot (point anchors, one body): ``cable_lengths`` equals
    ``|a_i - (x + R b_i)|`` computed here in numpy from the model's numbers, to 1e-14 m."""
    robot = paper_spatial()
    rng = np.random.default_rng(34)
    q = np.concatenate([rng.uniform(0.2, 0.8, (50, 3)), rng.uniform(-1.0, 1.0, (50, 3))], 1)
    base = np.array([c.attachments[0].location for c in robot.cables])
    local = np.array([c.attachments[1].location for c in robot.cables])
    moved = q[:, None, :3] + np.einsum("nij,mj->nmi", _euler_xyz(q[:, 3:]), local)
    want = np.linalg.norm(base[None] - moved, axis=-1)
    np.testing.assert_allclose(cable_lengths(robot, q), want, rtol=0, atol=1e-14)
