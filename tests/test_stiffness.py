"""Cable stiffness laws (CASPR's stiff cable kinds): each against an independent
computation, read from CASPR's files with the files' numbers, kept by the TOML model."""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import cablecap
from cablecap import FlexureVSD, ModelError, SeriesSpring, TorsionVSD, cable_stiffness
from cablecap.caspr import CasprWarning

SHARED = Path(__file__).resolve().parents[2] / "shared"
VSD = SHARED / "caspr-more" / "SCDM" / "planar_manipulators" / "2_DoF_VSD"
SPHERICAL = SHARED / "caspr-models" / "examples" / "Example_spherical"
SPATIAL7 = SHARED / "caspr-models" / "spatial7cable"


def test_flexure_is_the_slope_of_its_force_deformation_law() -> None:
    """K_vsd is df/dx of f = a x^2 + b x + c at the deformation x that gives f (found by
    numpy's polynomial roots), in series with K_cable. Numbers of CASPR's spherical
    example (a = 1.493e8, b = -35020, c = 19.28)."""
    law = FlexureVSD(3e9, 149300000.0, -35020.0, 19.28)
    for f in (20.0, 100.0, 300.0):
        roots = np.roots([law.a, law.b, law.c - f])
        x = max(r.real for r in roots if abs(r.imag) < 1e-12)  # the rising branch
        slope = 2 * law.a * x + law.b
        want = 1 / (1 / law.k_cable + 1 / slope)
        assert float(law.stiffness(f, 0.7)) == pytest.approx(want, rel=1e-9)


def test_torsion_spring_by_hand() -> None:
    """CASPR's torsion-spring law (CableModelVSDTorsionSpring) written out with math for
    the 2_DoF_VSD file's numbers: 4 springs, 0.00435 N m/rad, 0.01 m, K_cable 13000 N."""
    law = TorsionVSD(13000.0, 4, 0.00435, 0.01)
    for f, length in ((3.0, 0.3), (40.0, 0.5), (80.0, 0.9)):
        c = f * 0.01 / (2 * 4 * 0.00435)
        theta = (1.571 * c**3 + 1.251 * c**2 + 0.696 * c - 0.0000158) / (
            c**3 + 1.793 * c**2 + 1.271 * c + 0.695
        )
        chord = 2 * 0.01 * math.sin(theta)
        room = 4 * 0.01**2 - chord**2
        k_vsd = (4 * 4 * 0.00435) / room * (1 + chord * math.asin(chord / 0.02) / math.sqrt(room))
        want = 1 / (length / 13000.0 + 1 / k_vsd)
        assert float(law.stiffness(f, length)) == pytest.approx(want, rel=1e-12)
    # Stiffer with the force (a variable-stiffness device), never stiffer than the cable.
    k = law.stiffness(np.linspace(3, 80, 20), 0.5)
    assert np.all(np.diff(k) > 0) and np.all(k < 13000.0 / 0.5)


def test_series_spring_and_ideal_cables_on_a_robot() -> None:
    robot = cablecap.robots.paper_planar()
    first = dataclasses.replace(robot.cables[0], stiffness=SeriesSpring(2.0e4))
    robot = dataclasses.replace(robot, cables=(first, *robot.cables[1:]))
    q = np.array([[0.3, -0.4], [1.0, 2.0]])
    got = cable_stiffness(robot, q, np.full(robot.n_cables, 50.0))
    lengths = cablecap.cable_lengths(robot, q)
    np.testing.assert_allclose(got[:, 0], 2.0e4 / lengths[:, 0], rtol=1e-15)
    assert np.all(np.isinf(got[:, 1:]))
    with pytest.raises(cablecap.InputError, match="forces"):
        cable_stiffness(robot, q, np.ones(3))


@pytest.mark.parametrize(
    "law",
    [
        SeriesSpring(1.0e4),
        FlexureVSD(3e9, 1.493e8, -35020.0, 19.28),
        TorsionVSD(13000.0, 4, 0.00435, 0.01),
    ],
)
def test_toml_round_trip(law, tmp_path: Path) -> None:
    robot = cablecap.robots.paper_spatial()
    cables = tuple(
        cablecap.Cable(c.name, c.attachments, c.f_min, c.f_max, stiffness=law) for c in robot.cables
    )
    robot = cablecap.Robot(robot.name, robot.links, cables, gravity=robot.gravity)
    cablecap.save(robot, tmp_path / "r.toml")
    back = cablecap.load(tmp_path / "r.toml")
    assert back.cables == robot.cables


def test_bad_laws_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="k_cable"):
        TorsionVSD(-1.0, 4, 0.00435, 0.01)
    with pytest.raises(ModelError, match="whole number"):
        TorsionVSD(1.0, 2.5, 0.00435, 0.01)
    with pytest.raises(ModelError, match="stiffness law"):
        cablecap.Cable("c", cablecap.robots.paper_planar().cables[0].attachments, stiffness=3.0)
    robot = cablecap.robots.paper_planar()
    cablecap.save(robot, tmp_path / "r.toml")
    text = (tmp_path / "r.toml").read_text()
    bad = text.replace("f_min = 0.0\n", 'f_min = 0.0\nstiffness = { type = "spring" }\n', 1)
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(cablecap.LoadError, match="series_spring"):
        cablecap.load(tmp_path / "bad.toml")
    bad = text.replace("f_min = 0.0\n", 'f_min = 0.0\nstiffness = { type = "series_spring" }\n', 1)
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(cablecap.LoadError, match="'k'"):
        cablecap.load(tmp_path / "bad.toml")


@pytest.mark.skipif(not VSD.exists(), reason="CASPR files not in ../shared")
def test_caspr_stiff_cables_read_with_their_laws() -> None:
    """The 2_DoF_VSD file's torsion-spring and series-spring sets and the spherical
    example's flexure set: their laws hold the files' numbers and nothing is reported
    ignored."""
    bodies = VSD / "2_DoF_VSD_bodies.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("error", CasprWarning)
        torsion = cablecap.load(bodies, cable_set="basic")
        series = cablecap.load(bodies, cable_set="basic_linear")
        flexure = cablecap.load(
            SPHERICAL / "Example_spherical_bodies.xml", cable_set="VSD_6_cables"
        )
    assert {c.stiffness for c in torsion.cables} == {TorsionVSD(13000.0, 4, 0.00435, 0.01)}
    assert series.cables[0].stiffness == SeriesSpring(13000.0)
    assert flexure.cables[0].stiffness == FlexureVSD(3e9, 149300000.0, -35020.0, 19.28)
    # The capability metrics are those of the force bounds alone.
    cables = tuple(dataclasses.replace(c, stiffness=None) for c in torsion.cables)
    ideal = dataclasses.replace(torsion, cables=cables)
    q = np.full(torsion.dof, 0.2)
    assert cablecap.seacm(torsion, q) == cablecap.seacm(ideal, q)


@pytest.mark.skipif(not SPATIAL7.exists(), reason="CASPR files not in ../shared")
def test_caspr_diameter_is_read() -> None:
    robot = cablecap.load(SPATIAL7 / "spatial7cable_bodies.xml")
    assert robot.cables[0].diameter == 0.03
