"""Model files: the CASPR importer, cablecap's TOML format, hostile and bad files.

The CASPR robot files are test data in ``../shared/caspr-models/`` (never copied into the
repository); the tests that need them are skipped when that folder is absent.
"""

from __future__ import annotations

import builtins
import codecs
import dataclasses
import io
import math
import os
import re
import time
import warnings
from pathlib import Path

import defusedxml.ElementTree as DET
import numpy as np
import pytest

import cablecap
from cablecap import LoadError, ModelError, Robot, metrics, robots
from cablecap.caspr import (
    CasprInertiaWarning,
    CasprWarning,
    cable_set_ids,
    initial_pose,
    load_caspr,
)
from cablecap.modelfile import dumps, load, save
from poses import cable_lengths, joint_limit_poses

CASPR = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two_link_planar.toml"
PLANAR_XZ = CASPR / "MCDM" / "2R_planar_xz" / "2R_planar_xz_bodies.xml"
SPATIAL7 = CASPR / "spatial7cable" / "spatial7cable_bodies.xml"
SPHERICAL = CASPR / "examples" / "Example_spherical" / "Example_spherical_bodies.xml"
KNTU = CASPR / "SCDM" / "planar_manipulators" / "KNTU_planar" / "KNTU_planar_bodies.xml"

needs_caspr = pytest.mark.skipif(
    not CASPR.is_dir(), reason=f"CASPR test models not found at {CASPR}"
)


# ----------------------------------------------------------------------- helpers


def _cables_of(bodies: Path) -> Path:
    return bodies.with_name(bodies.name[: -len("_bodies.xml")] + "_cables.xml")


def _caspr_cases() -> list[object]:
    """(bodies file, cable set id) for every robot's default cable set and every other
    cable set holding only ``cable_ideal`` (found here independently of the loader)."""
    if not CASPR.is_dir():
        return [pytest.param(None, None, marks=pytest.mark.skip(reason="no CASPR models"))]
    cases: list[object] = []
    for bodies in sorted(CASPR.rglob("*_bodies.xml")):
        if "templates" in bodies.relative_to(CASPR).parts:
            continue
        root = DET.parse(_cables_of(bodies), forbid_dtd=False).getroot()
        default = root.get("default_cable_set")
        for cs in root.findall("cable_set"):
            sid = cs.get("id")
            if sid == default or all(c.tag == "cable_ideal" for c in cs):
                name = f"{bodies.relative_to(CASPR).parent}[{sid}]"
                cases.append(pytest.param(bodies, sid, id=name))
    return cases


def _load_quiet(bodies: Path, cable_set: str | None = None) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CasprInertiaWarning)
        return load_caspr(bodies, cable_set=cable_set)


def _line_of(text: str, needle: str, start: int = 0) -> int:
    """1-based line of the first ``needle`` in ``text`` at or after offset ``start``."""
    return text.count("\n", 0, text.index(needle, start)) + 1


# ------------------------------------------------------------- CASPR robot files


@needs_caspr
@pytest.mark.parametrize(("bodies", "cable_set"), _caspr_cases())
def test_caspr_robot_loads_and_evaluates(bodies: Path, cable_set: str) -> None:
    robot = _load_quiet(bodies, cable_set)
    assert robot.gravity == (0.0, 0.0, -9.81)
    assert robot.n_cables == len(
        DET.parse(_cables_of(bodies), forbid_dtd=False)
        .getroot()
        .find(f"cable_set[@id='{cable_set}']")
    )
    q = joint_limit_poses(robot)
    # kappa depends on the bodies only: test_engine checks it, file by file, against the
    # general route; here every cable set's sets.
    out = metrics.evaluate(robot, q, ("seacm", "wcw"))
    ok = np.all(cable_lengths(robot, q) > 1e-9, axis=-1)
    assert ok.sum() >= 15, "too few poses with every cable of non-zero length"
    for name, values in out.items():
        assert values.shape == (len(q),)
        assert not np.any(np.isnan(values[ok])), f"{name} is NaN at {q[ok][np.isnan(values[ok])]}"


@needs_caspr
@pytest.mark.parametrize(("bodies", "cable_set"), _caspr_cases())
def test_caspr_robot_toml_round_trip(bodies: Path, cable_set: str, tmp_path: Path) -> None:
    robot = _load_quiet(bodies, cable_set)
    again = load(save(robot, tmp_path / "robot.toml"))
    assert again == robot
    q = joint_limit_poses(robot)
    a = metrics.evaluate(robot, q, ("seacm", "wcw"))
    b = metrics.evaluate(again, q, ("seacm", "wcw"))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


@needs_caspr
def test_caspr_default_set_and_dispatch_from_either_file() -> None:
    robot = load(PLANAR_XZ)
    assert robot == load(_cables_of(PLANAR_XZ))
    assert robot == load_caspr(PLANAR_XZ, _cables_of(PLANAR_XZ), cable_set="basic_4_cables")
    assert robot.name == "2R_planar_xz"
    # The paper's file starts with a UTF-8 byte-order mark, and has <links> as its root.
    assert PLANAR_XZ.read_bytes().startswith(codecs.BOM_UTF8)
    assert [lk.name for lk in robot.links] == ["R_Y 1", "R_Y 2"]
    assert [lk.parent for lk in robot.links] == [0, 1]
    assert robot.links[1].location == (0.0, 0.0, 1.0)
    assert robot.links[0].inertia == ((0.083333, 0, 0), (0, 0.083333, 0), (0, 0, 0))
    c1 = robot.cables[0]
    assert (c1.name, c1.f_min, c1.f_max) == ("cable 1", 0.0, 250.0)
    assert [a.reference for a in c1.attachments] == ["com", "com"]
    assert c1.attachments[1].location == (0.1, 0.05, 0.3)


@needs_caspr
def test_caspr_multi_segment_cable_set() -> None:
    bodies = CASPR / "examples" / "Example_2R_planar_XZ" / "Example_2R_planar_XZ_bodies.xml"
    robot = load(bodies, cable_set="basic_multi_segment")
    assert [len(c.attachments) for c in robot.cables] == [3, 2, 3, 2]
    assert [a.link for a in robot.cables[0].attachments] == [0, 1, 2]
    basic = load(bodies)  # the default set "basic"
    assert [len(c.attachments) for c in basic.cables] == [2, 2, 2, 2]


@needs_caspr
def test_caspr_vsd_cable_set_loads_with_its_law(tmp_path: Path) -> None:
    """Example_spherical's VSD_6_cables set (<cable_vsd_flexure_linear>) loads with the
    file's force bounds and its flexure law, without a warning: apart from the law, the
    same robot as the file rewritten with <cable_ideal> and only the force bounds."""
    cables = _cables_of(SPHERICAL)
    assert load(SPHERICAL).n_cables == 4  # the default set holds ideal cables only
    ids, default = cable_set_ids(cables)
    assert default == "basic_4_cables"
    assert ids == ("basic_4_cables", "VSD_6_cables", "VSD_6_cables_2")
    text = cables.read_text()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = load(SPHERICAL, cable_set="VSD_6_cables")
    assert {type(c.stiffness) for c in robot.cables} == {cablecap.FlexureVSD}
    # The same set written as ideal cables, found independently by regular expressions.
    ideal = re.sub(r"\s*<K_cable>[^<]*</K_cable>", "", text)
    ideal = re.sub(
        r"\s*<vsd_force_deformation_relation>[^<]*</vsd_force_deformation_relation>", "", ideal
    )
    ideal = ideal.replace("cable_vsd_flexure_linear", "cable_ideal")
    (tmp_path / SPHERICAL.name).write_bytes(SPHERICAL.read_bytes())
    (tmp_path / cables.name).write_text(ideal)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rigid = load(tmp_path / SPHERICAL.name, cable_set="VSD_6_cables")
    cables_only = tuple(dataclasses.replace(c, stiffness=None) for c in robot.cables)
    assert dataclasses.replace(robot, cables=cables_only) == rigid
    first = text.index('id="VSD_6_cables"')
    in_set = re.findall(
        r"<force_min>([^<]*)</force_min>\s*<force_max>([^<]*)</force_max>",
        text[first : text.index("</cable_set>", first)],
    )
    assert len(in_set) == 6
    assert [(c.f_min, c.f_max) for c in robot.cables] == [(float(a), float(b)) for a, b in in_set]


@needs_caspr
def test_caspr_planar_inertia_completed_with_same_dynamics() -> None:
    """KNTU_planar gives Ixx = Iyy = 0, Izz = 0.1 (not a physical 3-D inertia). Its joint is
    PLANAR_XY, so only Izz matters: the loader completes the inertia and says so."""
    with pytest.warns(CasprInertiaWarning, match="only Izz matters"):
        robot = load(KNTU)
    lk = robot.links[0]
    assert lk.inertia[2][2] == 0.1 and lk.mass == 5.0
    q = joint_limit_poses(robot, n=3)
    # M of a planar body: diag(m, m, Izz) whatever the pose.
    np.testing.assert_allclose(
        cablecap.dynamics(robot, q).M,
        np.broadcast_to(np.diag([5.0, 5.0, 0.1]), (3, 3, 3)),
        rtol=0,
        atol=1e-15,
    )


# ----------------------------------------------------------- the paper's robots


@needs_caspr
def test_caspr_planar_reproduces_paper() -> None:
    robot = load(PLANAR_XZ)
    assert round(float(metrics.seacm(robot, [0.0, math.radians(150.0)])), 2) == 141.91
    # 1-degree periodic grid over [-pi, pi) x [-pi, pi): 360 x 360 poses.
    g = np.radians(np.arange(-180, 180))
    q = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1)
    out = metrics.evaluate(robot, q, ("seacm", "wcw"))
    assert round(100 * float(np.mean(out["seacm"] >= 0.0)), 1) == 87.1  # SW
    assert round(100 * float(np.mean(out["wcw"] == 1.0)), 1) == 67.4  # WCW


@needs_caspr
def test_caspr_spatial_matches_builtin() -> None:
    builtin = robots.paper_spatial()
    loaded = load(SPATIAL7, f_min=0.0, f_max=1000.0)  # the paper: 0..1000 N on all cables
    # The cable geometry (attachments, references, order, names) and, after the
    # override, the bounds are identical to the built-in's; the file gives 30 mm cables.
    assert {c.diameter for c in loaded.cables} == {0.03}
    assert loaded.with_cable_diameters(0.0).cables == builtin.cables
    assert loaded.attachment_points() == builtin.attachment_points()
    lf, lb = loaded.links[0], builtin.links[0]
    assert (lf.joint, lf.parent, lf.location, lf.mass, lf.com) == (
        lb.joint,
        lb.parent,
        lb.location,
        lb.mass,
        lb.com,
    )
    np.testing.assert_allclose(lf.q_min, lb.q_min, rtol=1e-15)
    np.testing.assert_allclose(lf.q_max, lb.q_max, rtol=1e-15)
    # The one difference: the CASPR file's inertia is diag(1, 1, 1), the built-in's is the
    # 0.3 x 0.2 x 0.1 m, 1 kg box's.
    assert lf.inertia == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    rng = np.random.default_rng(7)
    q = np.concatenate([rng.uniform(0.2, 0.8, (20, 3)), rng.uniform(-0.3, 0.3, (20, 3))], axis=-1)
    # Compared (1): the loaded cables on the built-in's link (box inertia) against
    # robots.paper_spatial() itself; this robot equals the built-in but for its name.
    hybrid = Robot(
        loaded.name, builtin.links, loaded.with_cable_diameters(0).cables, loaded.gravity
    )
    assert dataclasses.replace(hybrid, name=builtin.name) == builtin
    # Compared (2): the loaded robot as it is (unit inertia) against the built-in with
    # its inertia replaced by diag(1, 1, 1).
    unit = Robot(
        builtin.name,
        (dataclasses.replace(lb, inertia=lf.inertia),),
        builtin.cables,
        builtin.gravity,
    )
    # (1) needs no evaluation: the robots are equal fields for fields. (2) differs in the
    # name and in the joint limits' last bits (read from text), which no metric reads.
    got = metrics.evaluate(loaded, q, ("seacm", "kappa"))
    want = metrics.evaluate(unit, q, ("seacm", "kappa"))
    for name in ("seacm", "kappa"):
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=1e-12)


# ------------------------------------------------------------------- TOML format


@pytest.mark.parametrize("factory", sorted(robots.BUILTIN), ids=str)
def test_builtin_toml_round_trip(factory: str, tmp_path: Path) -> None:
    robot = robots.BUILTIN[factory]()
    path = save(robot, tmp_path / "robot.toml")
    again = load(path)
    assert again == robot
    q = joint_limit_poses(robot, n=5, seed=3)
    np.testing.assert_array_equal(metrics.seacm(again, q), metrics.seacm(robot, q))
    np.testing.assert_array_equal(metrics.kappa(again, q), metrics.kappa(robot, q))


def test_example_file_is_the_paper_planar_robot() -> None:
    example = load(EXAMPLE)
    builtin = robots.paper_planar()
    assert example.name == "two-link planar"
    assert dataclasses.replace(example, name=builtin.name) == builtin
    q = np.concatenate([joint_limit_poses(builtin, n=19, seed=5), [[0.0, math.radians(150.0)]]])
    np.testing.assert_allclose(
        metrics.seacm(example, q), metrics.seacm(builtin, q), rtol=0, atol=1e-9
    )
    assert round(float(metrics.seacm(example, q[-1])), 2) == 141.91


def test_toml_optional_keys_round_trip(tmp_path: Path) -> None:
    base = robots.paper_planar()
    links = (
        dataclasses.replace(base.links[0], q_min=(-1.0,), q_max=(1.0,)),
        dataclasses.replace(base.links[1], q_min=(-math.inf,), q_max=(2.5,)),
    )
    multi = cablecap.Cable(
        "multi",
        (
            cablecap.Attachment(0, (1.5, 0.0, 0.0), "com"),
            cablecap.Attachment(1, (0.1, 0.0, 0.2)),
            cablecap.Attachment(2, (0.1, 0.0, 0.3), "com"),
        ),
        1.0 / 7.0,
        1e300,
    )
    cables = (*base.cables[:3], multi)
    robot = Robot(
        'custom "quoted" name',
        links,
        cables,
        (0.1, -0.0, -9.80665),
        coordinates=("shoulder", "elbow"),
        periodic=(False, True),
    )
    text = dumps(robot)
    assert 'coordinates = ["shoulder", "elbow"]' in text
    assert "periodic = [false, true]" in text
    assert "q_min = [-inf]" in text
    again = load(save(robot, tmp_path / "r.toml"))
    assert again == robot
    assert [a.reference for a in again.cables[3].attachments] == ["com", "joint", "com"]
    # Defaults are not written: the built-in's file has no coordinates / periodic keys.
    assert "coordinates" not in dumps(base) and "periodic" not in dumps(base)


def test_toml_shorthands(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar()).replace(
        "inertia = [\n    [0.08333333333333333, 0.0, 0.0],\n"
        "    [0.0, 0.08333333333333333, 0.0],\n    [0.0, 0.0, 0.0],\n]",
        "inertia = [0.08333333333333333, 0.08333333333333333, 0.0]\nq_min = -3\nq_max = 3",
    )
    path = tmp_path / "short.toml"
    path.write_bytes(codecs.BOM_UTF8 + text.encode())  # a byte-order mark is fine too
    robot = load(path)
    assert (
        dataclasses.replace(
            robot,
            links=tuple(dataclasses.replace(lk, q_min=None, q_max=None) for lk in robot.links),
        )
        == robots.paper_planar()
    )
    assert robot.links[0].q_min == (-3.0,) and robot.links[1].q_max == (3.0,)


def test_overrides(tmp_path: Path) -> None:
    robot = load(EXAMPLE, f_max=[100.0, 200.0, 300.0, 400.0], gravity=(0.0, 0.0, -1.62))
    assert robot.f_max.tolist() == [100.0, 200.0, 300.0, 400.0]
    assert robot.f_min.tolist() == [0.0] * 4
    assert robot.gravity == (0.0, 0.0, -1.62)
    assert load(EXAMPLE, f_min=5.0).f_min.tolist() == [5.0] * 4
    with pytest.raises(LoadError, match=r"two_link_planar\.toml: override: .*f_min"):
        load(EXAMPLE, f_min=300.0)
    with pytest.raises(LoadError, match="needs 1 or 4 values"):
        load(EXAMPLE, f_max=[1.0, 2.0])


def test_save_refuses_force_bounds_function(tmp_path: Path) -> None:
    base = robots.paper_planar()
    robot = Robot(
        base.name,
        base.links,
        base.cables,
        base.gravity,
        force_bounds=lambda q: (base.f_min, base.f_max),
    )
    with pytest.raises(ModelError, match="force_bounds function"):
        save(robot, tmp_path / "r.toml")
    assert not (tmp_path / "r.toml").exists()


# ---------------------------------------------------------------- hostile XML

BODIES = """<?xml version="1.0" encoding="utf-8"?>
{doctype}
<bodies_system>
  <links display_range="-2 2 -2 2 -2 2" view_angle="0 0">
    <link_rigid num="1" name="upper">
      <joint type="R_Y" q_initial="0" q_min="-3" q_max="3"/>
      <physical>
        <mass>1.0</mass>
        <com_location>{com}</com_location>
        <end_location>0.0 0.0 1.0</end_location>
        <inertia ref="com">
          <Ixx>0.08</Ixx><Iyy>0.08</Iyy><Izz>0.0</Izz>
          <Ixy>0.0</Ixy><Ixz>0.0</Ixz><Iyz>0.0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>0</num>
        <location>0.0 0.0 0.0</location>
      </parent>
    </link_rigid>
    <link_rigid num="2" name="lower">
      <joint type="R_Y" q_initial="0"/>
      <physical>
        <mass>0.5</mass>
        <com_location>0.0 0.0 0.5</com_location>
        <end_location>0.0 0.0 1.0</end_location>
        <inertia ref="com">
          <Ixx>0.04</Ixx><Iyy>0.04</Iyy><Izz>0.0</Izz>
          <Ixy>0.0</Ixy><Ixz>0.0</Ixz><Iyz>0.0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>1</num>
        <location>0.0 0.0 1.0</location>
      </parent>
    </link_rigid>
  </links>
</bodies_system>
"""


def _cable(tag: str, name: str, base: str, link: int, tip: str, ref: str = "com") -> str:
    return f"""    <{tag} name="{name}" attachment_reference="{ref}">
      <properties>
        <force_min>0.0</force_min>
        <force_max>100</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>{base}</location>
        </attachment>
        <attachment>
          <link>{link}</link>
          <location>{tip}</location>
        </attachment>
      </attachments>
    </{tag}>
"""


def _cable_set(sid: str, tag: str = "cable_ideal") -> str:
    body = "".join(
        _cable(tag, f"cable {k}", f"{x} 0.0 0.0", link, f"{t} 0.0 0.3")
        for k, (x, link, t) in enumerate(
            ((-0.5, 1, -0.1), (-1.5, 2, -0.1), (0.5, 1, 0.1), (1.5, 2, 0.1)), start=1
        )
    )
    return f'  <cable_set id="{sid}">\n{body}  </cable_set>\n'


CABLES = (
    '<?xml version="1.0" encoding="utf-8"?>\n'
    '<!DOCTYPE cables SYSTEM "templates/cables.dtd">\n'
    '<cables default_cable_set="ideal">\n'
    + _cable_set("ideal")
    + _cable_set("springy", "cable_vsd_flexure_linear")
    + _cable_set("other")
    + "</cables>\n"
)

DOCTYPE = '<!DOCTYPE bodies_system SYSTEM "templates/bodies.dtd">'


def _write(tmp_path: Path, bodies: str, cables: str = CABLES, name: str = "t") -> Path:
    path = tmp_path / f"{name}_bodies.xml"
    path.write_text(bodies, encoding="utf-8")
    (tmp_path / f"{name}_cables.xml").write_text(cables, encoding="utf-8")
    return path


def _good_bodies(**changes: str) -> str:
    fields = {"doctype": DOCTYPE, "com": "0.0 0.0 0.5"}
    fields.update(changes)
    return BODIES.format(**fields)


def test_synthetic_caspr_files_load(tmp_path: Path) -> None:
    path = _write(tmp_path, _good_bodies())
    robot = load(path)
    assert [lk.name for lk in robot.links] == ["upper", "lower"]
    assert robot.links[0].q_min == (-3.0,) and robot.links[1].q_min is None
    assert robot.n_cables == 4
    assert load(path, cable_set="other") == robot
    # With a byte-order mark, too.
    bom = _write(tmp_path, "\ufeff" + _good_bodies(), "\ufeff" + CABLES, name="bom")
    assert bom.read_bytes().startswith(codecs.BOM_UTF8)
    assert dataclasses.replace(load(bom), name="t") == robot


class _OpenSpy:
    """Records every path opened through builtins.open, io.open and os.open."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.paths: list[str] = []
        for mod, name in ((builtins, "open"), (io, "open"), (os, "open")):
            original = getattr(mod, name)
            monkeypatch.setattr(mod, name, self._wrap(original))

    def _wrap(self, original):  # type: ignore[no-untyped-def]
        def spy(file, *args, **kwargs):  # type: ignore[no-untyped-def]
            self.paths.append(
                os.fsdecode(file) if isinstance(file, str | bytes | os.PathLike) else repr(file)
            )
            return original(file, *args, **kwargs)

        return spy


@pytest.fixture
def secret(tmp_path: Path) -> Path:
    path = tmp_path / "secret.txt"
    path.write_text("0.123456789 0.0 0.5 TOP-SECRET-CONTENT")
    return path


def test_external_entity_refused_and_nothing_read(
    tmp_path: Path, secret: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    doctype = f'<!DOCTYPE bodies_system [\n  <!ENTITY xxe SYSTEM "file://{secret}">\n]>'
    path = _write(tmp_path, _good_bodies(doctype=doctype, com="&xxe;"))
    spy = _OpenSpy(monkeypatch)
    with pytest.raises(LoadError) as err:
        load(path)
    msg = str(err.value)
    assert f"{path}:3:" in msg  # the line of the entity declaration
    assert "hostile XML" in msg and "external entity 'xxe'" in msg and "XXE" in msg
    assert "TOP-SECRET" not in msg and "0.123456789" not in msg
    assert all(Path(p).name != secret.name for p in spy.paths), spy.paths
    assert spy.paths == [str(path)]  # only the model file itself was opened


def test_external_parameter_entity_and_dtd_are_never_read(
    tmp_path: Path, secret: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A parameter entity pulling in a file: refused at its declaration.
    doctype = f'<!DOCTYPE bodies_system [\n  <!ENTITY % ext SYSTEM "file://{secret}">\n  %ext;\n]>'
    path = _write(tmp_path, _good_bodies(doctype=doctype))
    spy = _OpenSpy(monkeypatch)
    with pytest.raises(LoadError, match="external parameter entity 'ext'"):
        load(path)
    assert spy.paths == [str(path)]
    # An external DTD declaring the entity: never fetched, so the entity stays undefined.
    dtd = tmp_path / "evil.dtd"
    dtd.write_text(f'<!ENTITY xxe SYSTEM "file://{secret}">')
    doctype = f'<!DOCTYPE bodies_system SYSTEM "file://{dtd}">'
    path = _write(tmp_path, _good_bodies(doctype=doctype, com="&xxe;"), name="dtd")
    spy.paths.clear()
    with pytest.raises(LoadError, match=r"dtd_bodies\.xml:9: malformed XML: undefined entity"):
        load(path)
    assert spy.paths == [str(path)]


def test_billion_laughs_refused(tmp_path: Path) -> None:
    lol = ['  <!ENTITY lol0 "lol">']
    lol += [f'  <!ENTITY lol{k} "{f"&lol{k - 1};" * 10}">' for k in range(1, 10)]
    doctype = "<!DOCTYPE bodies_system [\n" + "\n".join(lol) + "\n]>"
    path = _write(tmp_path, _good_bodies(doctype=doctype).replace("upper", "&lol9;"))
    start = time.perf_counter()
    with pytest.raises(LoadError) as err:
        load(path)
    assert time.perf_counter() - start < 5.0
    msg = str(err.value)
    assert f"{path}:3:" in msg
    assert "entity 'lol0'" in msg and "billion laughs" in msg and "nothing was expanded" in msg


# ------------------------------------------------------------------- bad files


def _raises(path: Path, *needles: str, cable_set: str | None = None, tau_max: object = None) -> str:
    with pytest.raises(LoadError) as err:
        load(path, cable_set=cable_set, tau_max=tau_max)  # type: ignore[arg-type]
    msg = str(err.value)
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"
    return msg


def test_malformed_xml(tmp_path: Path) -> None:
    text = _good_bodies().replace("<mass>0.5</mass>", "<mass>0.5</mas>")
    path = _write(tmp_path, text)
    _raises(path, f"{path}:{_line_of(text, '</mas>')}:", "malformed XML", "mismatched tag")


def test_missing_mass(tmp_path: Path) -> None:
    text = _good_bodies().replace("<mass>0.5</mass>", "")
    path = _write(tmp_path, text)
    line = _line_of(text, "<physical>", text.index('name="lower"'))
    _raises(path, f"{path}:{line}:", '<link_rigid num="2" name="lower">', "missing <mass>")


def _axis_bodies(joint: str) -> str:
    return _good_bodies().replace('<joint type="R_Y" q_initial="0"/>', joint)


def test_joint_types_with_an_axis_load(tmp_path: Path) -> None:
    text = _axis_bodies('<joint type="R_AXIS" axis="0.6, 0 0.8" q_initial="0.25"/>')
    robot = load(_write(tmp_path, text))
    lower = robot.links[1]
    assert (lower.joint, lower.axis) == ("R_AXIS", (0.6, 0.0, 0.8))
    assert robot.dof == 2 and robot.units == ("rad", "rad")
    text = _axis_bodies('<joint type="P_AXIS" axis="0 0 -1" q_initial="0.1"/>')
    robot = load(_write(tmp_path, text, name="p"))
    assert (robot.links[1].joint, robot.links[1].axis) == ("P_AXIS", (0.0, 0.0, -1.0))
    assert robot.units == ("rad", "m")


def test_joint_axis_missing_bad_or_not_unit(tmp_path: Path) -> None:
    text = _axis_bodies('<joint type="R_AXIS" q_initial="0"/>')
    path = _write(tmp_path, text)
    _raises(path, f"{path}:{_line_of(text, 'R_AXIS')}:", 'name="lower"', "needs an axis attribute")
    text = _axis_bodies('<joint type="R_AXIS" axis="0 1" q_initial="0"/>')
    path = _write(tmp_path, text, name="short")
    _raises(path, f"{path}:{_line_of(text, 'R_AXIS')}:", "expected 3 numbers")
    text = _axis_bodies('<joint type="P_AXIS" axis="0 0 0" q_initial="0"/>')
    path = _write(tmp_path, text, name="zero")
    _raises(path, f"{path}:{_line_of(text, 'name="lower"')}:", "not all 0")
    # CASPR uses the axis as given; cablecap normalizes it and says so when it matters.
    text = _axis_bodies('<joint type="P_AXIS" axis="0 0 2" q_initial="0"/>')
    path = _write(tmp_path, text, name="long")
    with pytest.warns(CasprWarning, match=r"length 2; cablecap uses it normalized.*metres"):
        load(path)
    text = _axis_bodies('<joint type="R_AXIS" axis="0 0.9999 0" q_initial="0"/>')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load(_write(tmp_path, text, name="nearly"))


def test_actuated_joint_without_tau_max_is_unbounded(tmp_path: Path) -> None:
    """CASPR files give no joint actuator bounds: without tau_max an actuated joint's
    actuator is unbounded, as in CASPR (``test_unbounded_actuators.py``); tau_max bounds it."""
    text = _axis_bodies('<joint type="R_Y" actuated="true" q_initial="0"/>')
    path = _write(tmp_path, text)
    assert load(path).joint_actuators == ((1, -np.inf, np.inf),)
    robot = load(path, tau_max=2.5)
    assert robot.joint_actuators == ((1, -2.5, 2.5),)
    _raises(path, "tau_max has 2 values for 1 actuated coordinates", tau_max=[1.0, 2.0])


def test_initial_pose(tmp_path: Path) -> None:
    text = _axis_bodies('<joint type="R_Y" q_initial="-0.75"/>')
    path = _write(tmp_path, text)
    np.testing.assert_array_equal(initial_pose(path), [0.0, -0.75])
    path = _write(tmp_path, _axis_bodies('<joint type="R_Y"/>'), name="none")
    with pytest.raises(LoadError, match="no q_initial"):
        initial_pose(path)
    path = _write(tmp_path, _axis_bodies('<joint type="R_Y" q_initial="1 2"/>'), name="two")
    with pytest.raises(LoadError, match="expected 1 numbers"):
        initial_pose(path)


def test_quaternion_joint_refused(tmp_path: Path) -> None:
    text = _good_bodies().replace('type="R_Y" q_initial="0"/>', 'type="S_QUATERNION"/>')
    path = _write(tmp_path, text)
    _raises(path, f"{path}:{_line_of(text, 'S_QUATERNION')}:", "'S_QUATERNION'")


def test_unknown_cable_set(tmp_path: Path) -> None:
    path = _write(tmp_path, _good_bodies())
    _raises(path, "t_cables.xml:3:", "'nope' not found", "ideal, springy, other", cable_set="nope")


def test_vsd_cable_without_its_law_refused(tmp_path: Path) -> None:
    """A <cable_vsd_flexure_linear> giving force bounds only: CASPR's reader needs its
    K_cable and force-deformation law, and so does cablecap's (file, line, element)."""
    path = _write(tmp_path, _good_bodies())
    line = _line_of(CABLES, "<properties>", CABLES.index('id="springy"'))
    _raises(path, f"t_cables.xml:{line}:", "missing <K_cable>", cable_set="springy")


def test_passive_spring_without_stiffness_and_unknown_kinds_refused(tmp_path: Path) -> None:
    """A passive spring needs <K> and <l0> (springs that load: ``test_springs.py``); an
    unknown cable kind is refused."""
    for tag, needles in {
        "cable_passive_linear_spring": ("<properties>: missing <K>",),
        "cable_magic": ("cable kind <cable_magic> is not supported", "cable_vsd_torsion_spring"),
    }.items():
        cables = CABLES.replace(_cable_set("other"), _cable_set("other", tag))
        path = _write(tmp_path, _good_bodies(), cables, name=tag)
        at = cables.index(f"<{tag}")
        line = _line_of(cables, "<properties>" if "spring" in tag else f"<{tag}", at)
        _raises(
            path, f"_cables.xml:{line}:", f'<{tag} name="cable 1">', *needles, cable_set="other"
        )


def test_pulley_attachment_problems_refused(tmp_path: Path) -> None:
    """A pulley missing a field, a pulley after the cable's first attachment and an unknown
    pulley kind are refused with file, line and element (pulleys that load:
    ``test_pulleys.py``)."""
    incomplete = "<base_rotating_pulley><pulley_radius>0.1</pulley_radius></base_rotating_pulley>"
    cables = CABLES.replace("<attachment>", incomplete + "\n        <attachment>", 1)
    path = _write(tmp_path, _good_bodies(), cables, name="pulley")
    line = _line_of(cables, "<base_rotating_pulley>")
    _raises(
        path, f"pulley_cables.xml:{line}:", "<base_rotating_pulley>", "missing <fixed_location>"
    )
    second = (
        "</attachment>\n        <base_rotating_pulley><fixed_location>0 0 1</fixed_location>"
        "<pulley_radius>0.1</pulley_radius><cable_entry_vector>0 0 1</cable_entry_vector>"
        "</base_rotating_pulley>"
    )
    cables = CABLES.replace("</attachment>", second, 1)
    path = _write(tmp_path, _good_bodies(), cables, name="second")
    line = _line_of(cables, "<base_rotating_pulley>")
    _raises(path, f"second_cables.xml:{line}:", "must be the cable's first attachment")
    cables = CABLES.replace("<attachment>", "<winch_pulley/>\n        <attachment>", 1)
    path = _write(tmp_path, _good_bodies(), cables, name="kind")
    line = _line_of(cables, "<winch_pulley/>")
    _raises(path, f"kind_cables.xml:{line}:", "<winch_pulley> attachments are not supported")


def test_duplicate_cable_names_made_unique(tmp_path: Path) -> None:
    """CASPR accepts duplicate names; the loader renames the later ones name#2, name#3,
    skipping a name the file already uses, and says so once per set."""
    names = ["cable 1", "cable 1", "cable 1#2", "cable 1"]
    cables = CABLES
    for k in (2, 3, 4):
        cables = cables.replace(f'name="cable {k}"', f'name="{names[k - 1]}"', 1)
    path = _write(tmp_path, _good_bodies(), cables)
    with pytest.warns(CasprWarning, match="duplicate cable names made unique") as caught:
        robot = load(path)
    assert [c.name for c in robot.cables] == ["cable 1", "cable 1#3", "cable 1#2", "cable 1#4"]
    msg = str(caught[0].message)
    assert "t_cables.xml:4:" in msg and "'ideal'" in msg
    assert "'cable 1' -> 'cable 1#3'" in msg and "'cable 1' -> 'cable 1#4'" in msg
    # Nothing else changes: the same cables as the file with distinct names.
    plain = load(_write(tmp_path, _good_bodies(), name="plain"))
    assert [c.attachments for c in robot.cables] == [c.attachments for c in plain.cables]


def test_toml_refuses_duplicate_cable_names(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar()).replace('name = "cable 2"', 'name = "cable 1"')
    path = tmp_path / "dup.toml"
    path.write_text(text)
    _raises(path, str(path), "duplicate cable names ['cable 1']")


def test_toml_axis_key(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar())
    path = tmp_path / "axis.toml"
    path.write_text(text.replace('joint = "R_Y"', 'joint = "R_AXIS"\naxis = [0, -2, 0]', 1))
    robot = load(path)
    assert (robot.links[0].joint, robot.links[0].axis) == ("R_AXIS", (0.0, -2.0, 0.0))
    assert load(save(robot, tmp_path / "again.toml")) == robot
    path.write_text(text.replace('joint = "R_Y"', 'joint = "P_AXIS"', 1))
    _raises(path, "link 1 ('link 1')", "'P_AXIS' needs an axis")
    path.write_text(text.replace('joint = "R_Y"', 'joint = "R_Y"\naxis = [0, 1, 0]', 1))
    _raises(path, "link 1 ('link 1')", "'R_Y' takes no axis")
    path.write_text(text.replace('joint = "R_Y"', 'joint = "R_AXIS"\naxis = [0, 1]', 1))
    _raises(path, "link 1 ('link 1') axis: expected 3 numbers")


def test_link_numbering_out_of_order(tmp_path: Path) -> None:
    text = _good_bodies().replace('num="2" name="lower"', 'num="3" name="lower"')
    path = _write(tmp_path, text)
    line = _line_of(text, 'num="3"')
    _raises(path, f"{path}:{line}:", "numbered 1..n", 'num="2"')


def test_bad_parent_and_attachment_link(tmp_path: Path) -> None:
    text = _good_bodies().replace("<num>1</num>", "<num>2</num>")
    path = _write(tmp_path, text)
    _raises(path, f"{path}:{_line_of(text, '<parent>', text.index('lower'))}:", "parent 2")
    cables = CABLES.replace("<link>2</link>", "<link>5</link>", 1)
    path = _write(tmp_path, _good_bodies(), cables, name="att")
    _raises(path, f"att_cables.xml:{_line_of(cables, '<link>5</link>') - 1}:", "link 5")


def test_inertia_ref_and_attachment_reference(tmp_path: Path) -> None:
    text = _good_bodies().replace('<inertia ref="com">', '<inertia ref="joint">', 1)
    path = _write(tmp_path, text)
    line = _line_of(text, 'ref="joint"')
    _raises(path, f"{path}:{line}:", "<inertia ref='joint'>")
    cables = CABLES.replace('attachment_reference="com"', 'attachment_reference="base"', 1)
    path = _write(tmp_path, _good_bodies(), cables, name="ref")
    _raises(path, "ref_cables.xml:", "attachment_reference", "'base'")


def test_model_error_gets_file_and_line(tmp_path: Path) -> None:
    text = _good_bodies().replace("<mass>0.5</mass>", "<mass>-0.5</mass>")
    path = _write(tmp_path, text)
    line = _line_of(text, 'name="lower"')
    _raises(path, f"{path}:{line}:", "mass must be positive")


def test_missing_cables_file_and_unknown_types(tmp_path: Path) -> None:
    path = tmp_path / "lonely_bodies.xml"
    path.write_text(_good_bodies())
    _raises(path, "lonely_cables.xml does not exist")
    other = tmp_path / "robot.json"
    other.write_text("{}")
    _raises(other, "unknown model file type")
    xml = tmp_path / "robot.xml"
    xml.write_text("<robot/>")
    _raises(xml, "NAME_bodies.xml + NAME_cables.xml")
    with pytest.raises(LoadError, match="CASPR files only"):
        load(EXAMPLE, cable_set="basic")


def test_malformed_toml(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\ngravity = [0.0, 0.0, -9.81]\n[[links]\nname = "a"\n')
    _raises(path, f"{path}:3:", "malformed TOML")


def test_unknown_toml_key(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar())
    bad = text.replace("mass = 1.0", "mas = 1.0", 1)
    path = tmp_path / "typo.toml"
    path.write_text(bad)
    _raises(
        path,
        f"{path}:{_line_of(bad, 'mas =')}:",
        "link 1 ('link 1')",
        "unknown key 'mas'",
        "did you mean 'mass'",
    )
    path.write_text(text.replace("[[cables]]\n", '[[cables]]\ncolour = "red"\n', 1))
    _raises(path, "cable 1 ('cable 1')", "unknown key 'colour'")
    path.write_text(text.replace(', reference = "com" }', ', referance = "com" }', 1))
    _raises(path, "cable 1 ('cable 1') attachment 1", "unknown key 'referance'")
    path.write_text("gravitation = [0.0, 0.0, -9.81]\n" + text)
    _raises(path, "top level", "unknown key 'gravitation'")


def test_missing_toml_key(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar())
    second = text.index("[[links]]", text.index("[[links]]") + 1)
    bad = text[:second] + text[second:].replace("mass = 1.0\n", "", 1)
    path = tmp_path / "missing.toml"
    path.write_text(bad)
    _raises(path, str(path), "link 2 ('link 2')", "missing required key 'mass'")
    path.write_text(text.replace("f_max = 250.0\n", "", 1))
    _raises(path, "cable 1 ('cable 1')", "missing required key 'f_max'")
    path.write_text(text.replace("gravity = [0.0, 0.0, -9.81]\n", ""))
    _raises(path, "top level", "missing required key 'gravity'")


def test_bad_toml_values(tmp_path: Path) -> None:
    text = dumps(robots.paper_planar())
    path = tmp_path / "values.toml"
    cases = {
        ("mass = 1.0", 'mass = "heavy"'): "link 1 ('link 1') mass: expected a number",
        ("mass = 1.0", "mass = -1.0"): "link 1 ('link 1'): link 'link 1': mass must be positive",
        ("parent = 1", "parent = 1.0"): "link 2 ('link 2') parent: expected an integer",
        ('joint = "R_Y"', 'joint = "R_Q"'): "unknown joint type 'R_Q'",
        ("com = [0.0, 0.0, 0.5]", "com = [0.0, 0.5]"): "com: expected 3 numbers",
        ("f_min = 0.0", "f_min = true"): "cable 1 ('cable 1') f_min: expected a number",
        (', reference = "com" }', ', reference = "tip" }'): "reference must be",
    }
    for (old, new), needle in cases.items():
        path.write_text(text.replace(old, new, 1))
        _raises(path, str(path), needle)
    path.write_text('name = "x"\ngravity = [0, 0, -9.81]\ncables = []\n[links]\nname = "a"\n')
    _raises(path, "'links' must be a non-empty array of tables ([[links]] sections)")
