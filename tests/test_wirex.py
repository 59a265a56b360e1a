"""WireX's ``.wcrfx`` robot files (cablecap.wirex): every file of the shared WireX library
loads and evaluates at its home pose, the cable lengths and the structure matrix match a
hand computation from the file's numbers (point cables and WireX's pulley kinematics), bad
files are refused naming the culprit, and a converted model gives the same SEACM.

The files are read from ``shared/wirex-models`` beside the repository (never copied into
it); the tests that need them skip when it is absent.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import cablecap
from cablecap.cli import app
from cablecap.wirex import WirexWarning, home_pose, load_wirex

WIREX = Path(__file__).resolve().parents[2] / "shared" / "wirex-models"
CASPR = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"
FILES = sorted(WIREX.glob("*.wcrfx")) if WIREX.is_dir() else []

needs_files = pytest.mark.skipif(not FILES, reason=f"no WireX files in {WIREX}")
runner = CliRunner()


def _quiet_load(path: Path, **kwargs: object) -> cablecap.Robot:
    """load_wirex with its WirexWarnings (generator-default inertia and centre of gravity,
    flat geometry) silenced: these tests check geometry and metrics."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WirexWarning)
        return load_wirex(path, **kwargs)  # type: ignore[arg-type]


def _chains(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Base points a (m, 3), platform anchors b (m, 3), base orientations (m, 3, 3) and
    pulley radii (m,), read with xml.etree (a11 is row 1 column 1, a21 row 2 column 1)."""
    chains = ET.parse(path).getroot().find("robot/geometry").findall("chain")  # type: ignore[union-attr]
    a = np.array([[float(c.find("base").get(k)) for k in "xyz"] for c in chains])  # type: ignore[union-attr,arg-type]
    b = np.array([[float(c.find("platform").get(k)) for k in "xyz"] for c in chains])  # type: ignore[union-attr,arg-type]
    rot = np.array(
        [
            [[float(c.find("base").get(f"a{i}{j}")) for j in "123"] for i in "123"]  # type: ignore[union-attr,arg-type]
            for c in chains
        ]
    )
    radius = np.array([float(c.find("base").get("radius")) for c in chains])  # type: ignore[union-attr,arg-type]
    return a, b, rot, radius


def _rxyz(a: float, b: float, c: float) -> np.ndarray:
    """Rx(a) Ry(b) Rz(c), cablecap's SPATIAL_EULER_XYZ."""
    ca, sa, cb, sb, cc, sc = (
        math.cos(a),
        math.sin(a),
        math.cos(b),
        math.sin(b),
        math.cos(c),
        math.sin(c),
    )
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


@needs_files
def test_every_file_loads_and_evaluates_at_its_home_pose() -> None:
    """One call per file for SEACM and wrench closure, one for closed-form tensions: all
    finite where they must be, and consistent (closed-form tensions exist only where the
    SEACM says the robot can hold the pose: SEACM >= 0)."""
    assert len(FILES) >= 10
    for path in FILES:
        robot = _quiet_load(path)
        q = home_pose(robot)
        a, _, _, _ = _chains(path)
        np.testing.assert_allclose(q[:3], a.mean(axis=0), atol=1e-12)
        assert robot.dof == 6 and robot.n_cables == len(a)
        out = cablecap.evaluate(robot, q, ("seacm", "wcw"))
        assert np.isfinite(out["seacm"]), path.name
        assert out["wcw"] in (0.0, 1.0), path.name
        zero = np.zeros_like(q)
        t = cablecap.tensions(robot, q, zero, zero, method="closed_form")
        if bool(t.feasible):
            assert float(out["seacm"]) >= -1e-9, path.name
            assert np.all(t.forces >= robot.f_min - 1e-6) and np.all(t.forces <= robot.f_max + 1e-6)


@needs_files
def test_spatial_lengths_and_structure_matrix_match_a_hand_computation() -> None:
    """IPAnema (3R3T) at a pose off the home pose: l_i = |a_i - (r + R b_i)| and, with
    u_i the unit vector from the platform anchor to the base, the wrench rows
    [u_i; R b_i x u_i] are -L's rows mapped to the angular velocity: at angles 0 the
    Euler rates are the angular velocity, so L = -[u; b x u] exactly."""
    path = WIREX / "IPAnema.wcrfx"
    robot = _quiet_load(path)
    a, b, _, _ = _chains(path)
    q = home_pose(robot) + np.array([0.1, -0.2, 0.05, 0.0, 0.0, 0.0])
    dyn = cablecap.dynamics(robot, q)
    r = q[:3]
    span = a - (r + b)
    lengths = np.linalg.norm(span, axis=1)
    u = span / lengths[:, None]
    rows = np.hstack([u, np.cross(b, u)])
    np.testing.assert_allclose(dyn.lengths, lengths, rtol=1e-12)
    np.testing.assert_allclose(dyn.L, -rows, atol=1e-12)
    # And turned: lengths with R = Rx Ry Rz of the angles.
    q2 = q + np.array([0.0, 0.0, 0.0, 0.1, -0.2, 0.3])
    rot = _rxyz(*q2[3:])
    np.testing.assert_allclose(
        cablecap.dynamics(robot, q2).lengths,
        np.linalg.norm(a - (q2[:3] + b @ rot.T), axis=1),
        rtol=1e-12,
    )


@needs_files
def test_planar_lengths_and_structure_matrix_match_a_hand_computation() -> None:
    """2DIPAnema2 read as the planar robot its geometry describes (1R2T: x, y, theta about
    z): l_i from the 3-D anchors, rows [u_x, u_y, (R b x u)_z] as WireX's 1R2T structure
    matrix keeps them; and, as declared (3R3T), a warning that the geometry is flat."""
    path = WIREX / "2DIPAnema2.wcrfx"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_wirex(path)
    assert any("lies in the plane z = 0" in str(w.message) for w in caught)
    robot = _quiet_load(path, motion_pattern="1R2T")
    assert robot.links[0].joint == "PLANAR_XY"
    a, b, _, _ = _chains(path)
    q = home_pose(robot) + np.array([0.3, -0.2, 0.15])
    c, s = math.cos(q[2]), math.sin(q[2])
    rb = b @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
    span = a - (np.array([q[0], q[1], 0.0]) + rb)
    lengths = np.linalg.norm(span, axis=1)
    u = span / lengths[:, None]
    rows = np.column_stack([u[:, 0], u[:, 1], np.cross(rb, u)[:, 2]])
    dyn = cablecap.dynamics(robot, q)
    np.testing.assert_allclose(dyn.lengths, lengths, rtol=1e-12)
    np.testing.assert_allclose(dyn.L, -rows, atol=1e-12)


@needs_files
def test_pulley_lengths_match_wirex_pulley_kinematics() -> None:
    """With pulleys=True each cable's length is WireX's (doInverseKinematicsPulleyEx),
    computed here by hand: b_i = R_base^T (r + R p_i - a_i) in the pulley frame, its
    distance from the swivel (z) axis b_xy and height b_z; free length
    l_f = sqrt(b_z^2 + (b_xy - r_p)^2 - r_p^2), wrap angle
    beta = acos(l_f / |BM|) + acos(b_z / |BM|) with |BM| = sqrt((b_xy - r_p)^2 + b_z^2),
    and l = beta r_p + l_f."""
    path = WIREX / "IPAnema.wcrfx"
    robot = _quiet_load(path, pulleys=True)
    a, p, rot_base, rp = _chains(path)
    q = home_pose(robot) + np.array([0.3, -0.4, 0.2, 0.1, -0.05, 0.2])
    rot = _rxyz(*q[3:])
    bi = np.einsum("kji,kj->ki", rot_base, q[:3] + p @ rot.T - a)
    bxy, bz = np.hypot(bi[:, 0], bi[:, 1]), bi[:, 2]
    bm = np.hypot(bxy - rp, bz)
    free = np.sqrt(bz**2 + (bxy - rp) ** 2 - rp**2)
    beta = np.arccos(free / bm) + np.arccos(bz / bm)
    np.testing.assert_allclose(cablecap.dynamics(robot, q).lengths, beta * rp + free, rtol=1e-10)
    # The point model's lengths differ from these by the pulleys' wraps (beta up to ~pi).
    point = _quiet_load(path)
    assert np.all(np.abs(cablecap.dynamics(point, q).lengths - (beta * rp + free)) > 1e-3)


# --------------------------------------------------------------------------- bad input


def _variant(tmp_path: Path, old: str, new: str, name: str = "bad.wcrfx") -> Path:
    """IPAnema.wcrfx with its first ``old`` replaced by ``new``."""
    text = (WIREX / "IPAnema.wcrfx").read_text()
    assert old in text
    out = tmp_path / name
    out.write_text(text.replace(old, new, 1))
    return out


@needs_files
@pytest.mark.parametrize(
    ("old", "new", "culprits"),
    [
        ("</geometry>", "</geometri>", ("bad.wcrfx:", "malformed XML")),
        (
            'x="-2.000000" y="1.500000" z="2.000000"',
            'x="-2.0" z="2.0"',
            ("bad.wcrfx:5:", '<chain id="1">', "no y attribute"),
        ),
        ('motionpattern="3R3T"', 'motionpattern="4R3T"', ("bad.wcrfx:2:", "'4R3T'", "1R2T")),
        ('mass="25.000000"', 'mass="heavy"', ("bad.wcrfx:37:", "mass", "'heavy'")),
        ('f_max="720.000000"', 'f_max="0.000000"', ("bad.wcrfx", "f_max = 0", "pass f_max=")),
    ],
)
def test_bad_files_are_refused_naming_the_culprit(
    tmp_path: Path, old: str, new: str, culprits: tuple[str, ...]
) -> None:
    path = _variant(tmp_path, old, new)
    with pytest.raises(cablecap.LoadError) as err, warnings.catch_warnings():
        warnings.simplefilter("ignore", WirexWarning)
        cablecap.load(path)
    for c in culprits:
        assert c in str(err.value), (c, str(err.value))


@needs_files
def test_entities_are_refused(tmp_path: Path) -> None:
    path = _variant(tmp_path, "<models", '<!DOCTYPE m [<!ENTITY x "y">]>\n<models')
    with pytest.raises(cablecap.LoadError, match="hostile XML"):
        cablecap.load(path)


@needs_files
def test_force_limits_come_from_the_application_else_the_winch(tmp_path: Path) -> None:
    """Segesta has <application min_cable_load="40" max_cable_load="1000">, IPAnema a winch
    f_max of 720 N and a cable minimum_load of 0; f_max / f_min given replace them, and a
    file without a usable f_max loads once one is given."""
    seg = _quiet_load(WIREX / "Segesta.wcrfx")
    assert set(seg.f_min) == {40.0} and set(seg.f_max) == {1000.0}
    ipa = _quiet_load(WIREX / "IPAnema.wcrfx")
    assert set(ipa.f_min) == {0.0} and set(ipa.f_max) == {720.0}
    none = _variant(tmp_path, 'f_max="720.000000"', 'f_max="0.000000"')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WirexWarning)
        lo = cablecap.load(WIREX / "IPAnema.wcrfx", f_min=5.0, f_max=300.0)
        assert set(cablecap.load(none, f_max=500.0).f_max) == {500.0}
    assert set(lo.f_min) == {5.0} and set(lo.f_max) == {300.0}


@needs_files
def test_inertia_completion_and_warnings(tmp_path: Path) -> None:
    """``Ixx="14"`` alone (missing entries 0) is not physical: replaced by 14 I with a
    warning; HRPCables' full tensor diag(2, 3, 4) is taken as given."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ipa = load_wirex(WIREX / "IPAnema.wcrfx")
        hrp = load_wirex(WIREX / "HRPCables.wcrfx")
    said = [str(w.message) for w in caught if issubclass(w.category, WirexWarning)]
    assert len(said) == 2, said  # IPAnema's inertia and centre of gravity; HRPCables none
    assert "not a physical inertia" in said[0] and "centre of gravity" in said[1]
    np.testing.assert_array_equal(ipa.links[0].inertia, 14.0 * np.eye(3))
    np.testing.assert_array_equal(hrp.links[0].inertia, np.diag([2.0, 3.0, 4.0]))
    assert hrp.links[0].mass == 5.0 and hrp.links[0].com == (0.0, 0.0, 0.2)
    assert hrp.gravity == (0.0, 0.0, -9.81)


# --------------------------------------------------------------------------- CLI


@needs_files
def test_convert_then_pose_gives_the_same_seacm(tmp_path: Path) -> None:
    """``cablecap convert X.wcrfx out.toml`` then ``cablecap pose out.toml``: the same
    robot, hence the same SEACM as ``cablecap pose X.wcrfx``."""
    src = WIREX / "CableMasterRobot.wcrfx"
    out = tmp_path / "robot.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WirexWarning)
        done = runner.invoke(app, ["convert", str(src), str(out)])
        assert done.exit_code == 0, done.output
        q = ",".join(repr(float(v)) for v in home_pose(cablecap.load(src)))
        direct = runner.invoke(app, ["pose", str(src), "--q", q, "--json"])
    converted = runner.invoke(app, ["pose", str(out), "--q", q, "--json"])
    assert direct.exit_code == 0 and converted.exit_code == 0, (direct.output, converted.output)
    seacm = [
        float(re.search(r'"seacm": (-?[0-9.e+-]+)', r.stdout).group(1)) for r in (direct, converted)
    ]  # type: ignore[union-attr]
    assert seacm[0] == seacm[1]


@needs_files
def test_cli_needs_f_max_for_a_file_without_one(tmp_path: Path) -> None:
    path = _variant(tmp_path, 'f_max="720.000000"', 'f_max="0.000000"')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", WirexWarning)
        refused = runner.invoke(app, ["convert", str(path), str(tmp_path / "a.toml")])
        assert refused.exit_code == 2 and "--f-max" in refused.stderr, refused.output
        done = runner.invoke(
            app, ["convert", str(path), str(tmp_path / "a.toml"), "--f-max", "400"]
        )
    assert done.exit_code == 0, done.output
    assert set(cablecap.load(tmp_path / "a.toml").f_max) == {400.0}


# --------------------------------------------------------------------------- CASPR


def _caspr_twin(name: str) -> Path | None:
    found = sorted(p for p in CASPR.rglob("*_bodies.xml") if name.lower() in p.name.lower())
    return found[0] if found else None


@needs_files
@pytest.mark.parametrize("name", ["IPAnema", "CoGiRo", "Segesta"])
def test_caspr_and_wirex_versions_side_by_side(name: str) -> None:
    """CASPR's library and WireX's both describe IPAnema, CoGiRo and Segesta, with their
    own numbers: CASPR's models carry real platform masses and inertias and their own
    frame origins and force limits, WireX's files the WireLib generator defaults (25 kg,
    ``Ixx="14"``, centre of gravity (0, 1, 0.2)) and winch or application limits. So
    they are compared, not forced equal: same d, and each evaluates at its own home pose
    (the centroid of its base points, angles 0)."""
    twin = _caspr_twin(name) if CASPR.is_dir() else None
    if twin is None:
        pytest.skip(f"no CASPR model named like {name!r} under {CASPR}")
    wirex = _quiet_load(WIREX / f"{name}.wcrfx")
    caspr = cablecap.load(twin)
    assert caspr.dof == wirex.dof == 6
    for robot in (wirex, caspr):
        assert np.isfinite(cablecap.seacm(robot, home_pose(robot)))
