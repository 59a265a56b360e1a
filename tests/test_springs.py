"""Passive springs (CASPR's ``cable_passive_linear_spring``) enter eq. (1) like gravity.

The oracle: the springs' wrench sum_s k (l_s - l0) dl_s/dq, computed here from the planar
geometry written by hand (lengths in NumPy, their derivatives by central differences),
given to the *spring-free* robot as a constant external wrench: its G plus that wrench is
the spring robot's G, and the spring robot's SEACM equals the 2^m corners + ConvexHull
distance of the spring-free robot's acceleration set shifted by it. CASPR's
Passive_springs_planar loads with its springs as in the file.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import cablecap
from cablecap import Attachment, Cable, Link, ModelError, Robot, Spring
from cablecap.caspr import CasprInertiaWarning
from cablecap.modelfile import load, save
from oracles import hull_signed_distance

MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"

BASE = ((0.0, -2.0, 2.0), (0.0, 2.0, 2.0), (0.0, 2.0, -2.0), (0.0, -2.0, -2.0))
PLATFORM = ((0.0, -0.3, 0.1), (0.0, 0.3, 0.1), (0.0, 0.3, -0.1), (0.0, -0.3, -0.1))
#: (base point, platform point, stiffness N/m, rest length m)
SPRINGS = (
    ((0.0, 0.0, 3.0), (0.0, 0.0, 0.1), 40.0, 1.5),
    ((0.0, 2.5, 0.0), (0.0, 0.3, 0.0), 25.0, 3.0),  # compressed at the poses below: pushes
)


def robots() -> tuple[Robot, Robot]:
    """A PLANAR_YZ platform on four cables, with and without two springs."""
    body = Link(
        "platform",
        "PLANAR_YZ",
        mass=3.0,
        inertia=((0.05, 0.0, 0.0), (0.0, 0.03, 0.0), (0.0, 0.0, 0.03)),
    )
    cables = tuple(
        Cable(f"c{i}", (Attachment(0, b), Attachment(1, p)), 1.0, 80.0)
        for i, (b, p) in enumerate(zip(BASE, PLATFORM, strict=True))
    )
    springs = tuple(
        Spring(f"s{i}", (Attachment(0, b), Attachment(1, p)), k, l0)
        for i, (b, p, k, l0) in enumerate(SPRINGS)
    )
    plain = Robot("planar", (body,), cables)
    return Robot("planar", (body,), cables, springs=springs), plain


def spring_wrench(q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """sum_s k (l_s - l0) dl_s/dq at q = (y, z, theta), written here."""

    def length(q: np.ndarray, base: tuple[float, ...], local: tuple[float, ...]) -> float:
        y, z, t = q
        py, pz = local[1], local[2]
        world = np.array([y + np.cos(t) * py - np.sin(t) * pz, z + np.sin(t) * py + np.cos(t) * pz])
        return float(np.linalg.norm(world - np.array(base[1:])))

    out = np.zeros(3)
    for base, local, k, l0 in SPRINGS:
        grad = np.array(
            [
                (length(q + h * e, base, local) - length(q - h * e, base, local)) / (2 * h)
                for e in np.eye(3)
            ]
        )
        out += k * (length(q, base, local) - l0) * grad
    return out


def test_spring_wrench_enters_g_and_every_metric_sees_it() -> None:
    with_springs, plain = robots()
    q = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.15], [-0.4, 0.5, -0.2], [0.1, 0.8, 0.3]])
    w = np.array([spring_wrench(x) for x in q])
    dyn, dyn0 = cablecap.dynamics(with_springs, q), cablecap.dynamics(plain, q)
    np.testing.assert_allclose(dyn.G, dyn0.G + w, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(dyn.M, dyn0.M)
    np.testing.assert_array_equal(dyn.L, dyn0.L)
    # The SEACM of the spring robot = that of the spring-free one under the constant
    # external wrench w (eq. 1: M qdd + G + w = -L^T f), by corners + ConvexHull.
    got = cablecap.seacm(with_springs, q)
    m_inv = np.linalg.inv(dyn0.M)
    for k in range(len(q)):
        gens = -m_inv[k] @ dyn0.L[k].T
        centre = -m_inv[k] @ (dyn0.G[k] + w[k])
        want = hull_signed_distance(
            gens, plain.f_min, plain.f_max, centre, np.zeros((1, plain.dof))
        )[0]
        size = float(np.linalg.norm(gens, axis=0) @ plain.f_max)
        assert got[k] == pytest.approx(want, rel=0, abs=1e-8 * size)
    # The springs matter here: their wrench is a sizeable part of the weight's.
    assert np.all(np.abs(w[:, 1]) > 0.1 * 3.0 * 9.81)


def test_spring_validation_and_toml_round_trip(tmp_path: Path) -> None:
    with_springs, _ = robots()
    path = save(with_springs, tmp_path / "springs.toml")
    assert "[[springs]]" in path.read_text()
    assert load(path) == with_springs
    atts = (Attachment(0, (0.0, 0.0, 1.0)), Attachment(1, (0.0, 0.0, 0.0)))
    with pytest.raises(ModelError, match="stiffness must be >= 0"):
        Spring("s", atts, -1.0, 0.5)
    with pytest.raises(ModelError, match="rest_length must be >= 0"):
        Spring("s", atts, 1.0, -0.5)
    with pytest.raises(ModelError, match="spring 's': needs at least 2 attachments, got 1"):
        Spring("s", atts[:1], 1.0, 0.5)
    body = with_springs.links
    with pytest.raises(ModelError, match="spring 's': every attachment is on the base"):
        Robot("r", body, with_springs.cables, springs=(Spring("s", atts[:1] * 2, 1.0, 0.0),))


@pytest.mark.skipif(not MORE.is_dir(), reason=f"no {MORE}")
def test_caspr_passive_springs_load_as_in_the_file() -> None:
    bodies = MORE / "SCDM" / "planar_manipulators" / "Passive_springs_planar"
    bodies = bodies / "Passive_springs_planar_bodies.xml"
    text = bodies.with_name("Passive_springs_planar_cables.xml").read_text()
    for set_id in ("one_spring", "four_springs"):
        block = text[text.index(f'id="{set_id}"') :]
        block = block[: block.index("</cable_set>")]
        want = re.findall(
            r'<cable_passive_linear_spring name="([^"]+)".*?<K>([^<]+)</K>\s*<l0>([^<]+)</l0>',
            block,
            flags=re.S,
        )
        with pytest.warns(CasprInertiaWarning):  # its planar inertia (test_loaders.py)
            robot = load(bodies, cable_set=set_id)
        got = [(sp.name, sp.stiffness, sp.rest_length) for sp in robot.springs]
        assert got == [(n, float(k), float(l0)) for n, k, l0 in want] and got
        assert robot.n_cables == block.count("<cable_ideal")
