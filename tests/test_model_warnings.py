"""Warn, don't refuse, where CASPR computes: a non-physical inertia is a warning naming the
file, line, link and principal moments, the model computes as given, and strict loading
(``strict=True``, ``--strict``) refuses it; on the command line every warning is one line."""

from __future__ import annotations

import dataclasses
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import cablecap
from cablecap import InertiaWarning, LoadError, ModelWarning
from cablecap.cli import app

CASPR = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"
SPHERICAL = CASPR / "examples" / "Example_spherical" / "Example_spherical_bodies.xml"
KNTU = CASPR / "SCDM" / "planar_manipulators" / "KNTU_planar" / "KNTU_planar_bodies.xml"
needs_caspr = pytest.mark.skipif(not SPHERICAL.exists(), reason="CASPR models not present")

#: Principal moments 1, 1, 3: I1 + I2 < I3, no real body has them.
BAD_IZZ = "3.0"


def _bad_spherical(tmp_path: Path) -> tuple[Path, int]:
    """A copy of CASPR's spherical example whose link has Izz = 3 (Ixx = Iyy = 1): a
    spherical joint turns the link about every axis, so no completion applies. Returns the
    bodies file and the line of its ``<link_rigid>``."""
    text = SPHERICAL.read_text()
    assert text.count("<Izz>1.0</Izz>") == 1
    bodies = tmp_path / "Example_spherical_bodies.xml"
    bodies.write_text(text.replace("<Izz>1.0</Izz>", f"<Izz>{BAD_IZZ}</Izz>"))
    shutil.copy(SPHERICAL.with_name("Example_spherical_cables.xml"), tmp_path)
    line = 1 + text[: text.index("<link_rigid")].count("\n")
    return bodies, line


def test_a_link_with_a_non_physical_inertia_warns_and_is_kept() -> None:
    for inertia, why in (
        (((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.3)), "I1 + I2 < I3"),
        (((0.1, 0, 0), (0, 0.1, 0), (0, 0, -0.01)), "a negative principal moment"),
    ):
        with pytest.warns(InertiaWarning, match="forearm") as said:
            link = cablecap.Link("forearm", "R_Z", inertia=inertia)
        assert why in str(said[0].message)
        np.testing.assert_array_equal(link.inertia, inertia)
    assert issubclass(InertiaWarning, ModelWarning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cablecap.Link("rod", "R_Z", inertia=((0.0, 0, 0), (0, 0.1, 0), (0, 0, 0.1)))


@needs_caspr
def test_caspr_file_with_a_non_physical_inertia_computes_with_one_warning(
    tmp_path: Path,
) -> None:
    bodies, line = _bad_spherical(tmp_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = cablecap.load(bodies)
    said = [str(w.message) for w in caught if issubclass(w.category, InertiaWarning)]
    assert len(said) == 1, said
    assert said[0].startswith(f"{bodies}:{line}: ")
    assert "principal moments [1.0, 1.0, 3.0]" in said[0]
    assert robot.links[0].inertia[2][2] == float(BAD_IZZ)
    # M at the initial pose (Euler angles 0, angular velocity = qdot) is the inertia as
    # given moved to the joint (parallel axes), and SEACM is a number.
    link = robot.links[0]
    c = np.asarray(link.com)
    about_joint = np.diag([1.0, 1.0, 3.0]) + link.mass * (c @ c * np.eye(3) - np.outer(c, c))
    q = np.zeros(robot.dof)
    np.testing.assert_allclose(cablecap.dynamics(robot, q).M, about_joint, rtol=1e-12)
    assert math.isfinite(float(cablecap.seacm(robot, q)))


@needs_caspr
def test_strict_loading_refuses_it_naming_the_file_and_line(tmp_path: Path) -> None:
    bodies, line = _bad_spherical(tmp_path)
    with pytest.raises(LoadError) as exc:
        cablecap.load(bodies, strict=True)
    assert str(exc.value).startswith(f"{bodies}:{line}: ")
    assert "I1 + I2 < I3" in str(exc.value)
    # The strict scope ends with the call: the process's warning filters are as before.
    with pytest.warns(InertiaWarning):
        cablecap.load(bodies)


def test_toml_with_a_non_physical_inertia_warns_and_strict_refuses(tmp_path: Path) -> None:
    robot = cablecap.robots.paper_planar()
    path = tmp_path / "bad.toml"
    with pytest.warns(InertiaWarning):
        link = dataclasses.replace(robot.links[0], inertia=((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.5)))
        bad = dataclasses.replace(robot, links=(link, *robot.links[1:]))
        cablecap.save(bad, path)
    with pytest.warns(InertiaWarning, match="I1 \\+ I2 < I3"):
        assert cablecap.load(path).links[0].inertia[2][2] == 0.5
    with pytest.raises(LoadError, match=f"^{path}: .*strict"):
        cablecap.load(path, strict=True)


@needs_caspr
def test_cli_prints_each_warning_on_one_line_and_strict_exits_2(tmp_path: Path) -> None:
    bodies, line = _bad_spherical(tmp_path)
    runner = CliRunner()
    ok = runner.invoke(app, ["pose", str(bodies), "--q", "0,0,0", "--metrics", "sw"])
    assert ok.exit_code == 0, ok.output
    warned = [x for x in ok.stderr.splitlines() if x.startswith("cablecap: warning: ")]
    assert warned == [x for x in ok.stderr.splitlines() if x.strip()], ok.stderr
    assert len(warned) == 1 and f"{bodies}:{line}:" in warned[0]
    assert "sw" in ok.stdout
    bad = runner.invoke(app, ["--strict", "pose", str(bodies), "--q", "0,0,0"])
    assert bad.exit_code == 2
    assert bad.stderr.count("\n") == 1 and bad.stderr.startswith("cablecap: error: ")
    assert f"{bodies}:{line}:" in bad.stderr


@pytest.mark.skipif(not KNTU.exists(), reason="CASPR models not present")
def test_cli_shows_a_reader_warning_without_its_source_line() -> None:
    """KNTU_planar's inertia is completed with a CasprInertiaWarning: one line, no path of
    cablecap's source."""
    out = CliRunner().invoke(app, ["pose", str(KNTU), "--q", "0,0,0", "--metrics", "sw"])
    assert out.exit_code == 0, out.output
    lines = [x for x in out.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("cablecap: warning: ")
    assert "only Izz matters" in lines[0] and "site-packages" not in out.stderr
    assert "cablecap/" not in out.stderr.replace(str(KNTU), "")
