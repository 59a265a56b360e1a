"""Every robot / cable-set pair of ``../shared/caspr-more/`` loads or is refused with a reason.

These are CASPR's robots that need more than ideal cables on axis-aligned joints
(``../shared/caspr-more/README.md``). Each pair either loads, or raises a
:class:`~cablecap.LoadError` that names the file and line and says why (the expected
reason of each refused pair is pinned below); a pair that loads round-trips through
cablecap's TOML format, and where the suite can afford its compilation (d <= 3) its SEACM
at the file's initial pose equals the 2^m corners + ConvexHull distance. The others'
SEACM is measured by ``benchmarks/bench_caspr.py``: RoboyLeftArm (4 DoF, 11 cables, 165
facet subsets) and BioBiped compile for 15-50 s here, and 8S_neck and SJTUSnake (24 DoF)
need the many-DoF method of issue 10; RoboyLeftArm's R_AXIS dynamics are checked against
pinocchio on a robot of the same joints in ``test_dynamics.py``. The tests skip when the
folder is absent.
"""

from __future__ import annotations

import re
import warnings
from collections import Counter
from pathlib import Path

import defusedxml.ElementTree as DET
import numpy as np
import pytest

import cablecap
from cablecap import LoadError
from cablecap.caspr import CasprWarning, initial_pose
from cablecap.modelfile import load, save
from oracles import hull_signed_distance

MORE = Path(__file__).resolve().parents[2] / "shared" / "caspr-more"

#: Pairs refused today, and a piece of the reason each must give.
REFUSED: dict[str, str] = {}

#: Hybrid robots (joints with actuated="true"): the files give no actuator bounds, so they
#: load with unbounded actuators (CASPR's meaning), and with tau_max (N m or N, here the
#: same for every actuated coordinate) bounded.
HYBRID = {"HCDM/FASTKIT_Planar", "HCDM/SpiderBot_UR3"}
TAU_MAX = 50.0

#: The largest robot whose SEACM the suite computes (compile time grows fast with d).
MAX_DOF = 3


def _pairs() -> list[object]:
    if not MORE.is_dir():
        return [pytest.param(None, None, marks=pytest.mark.skip(reason=f"no {MORE}"))]
    out: list[object] = []
    for bodies in sorted(MORE.rglob("*_bodies.xml")):
        cables = bodies.with_name(bodies.name[: -len("_bodies.xml")] + "_cables.xml")
        for cs in DET.parse(cables, forbid_dtd=False).getroot().findall("cable_set"):
            name = f"{bodies.relative_to(MORE).parent}[{cs.get('id')}]"
            out.append(pytest.param(bodies, cs.get("id"), id=name))
    return out


@pytest.mark.parametrize(("bodies", "cable_set"), _pairs())
def test_pair_loads_or_is_refused_with_a_reason(
    bodies: Path, cable_set: str, tmp_path: Path
) -> None:
    pair = f"{bodies.relative_to(MORE).parent}[{cable_set}]"
    if pair in REFUSED:
        with pytest.raises(LoadError) as err:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                load(bodies, cable_set=cable_set)
        msg = str(err.value)
        # file:line: first, then the reason.
        assert re.match(rf"{re.escape(str(bodies.parent))}/\w+_(bodies|cables)\.xml:\d+: ", msg)
        assert REFUSED[pair] in msg
        assert "not supported yet" in msg or "does not model yet" in msg
        return
    folder = str(bodies.relative_to(MORE).parent)
    tau_max = None
    if folder in HYBRID:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            free = load(bodies, cable_set=cable_set)
        assert free.unbounded_coordinates
        assert all(a.tau_max == np.inf for a in free.joint_actuators)
        assert load(save(free, tmp_path / "free.toml")) == free  # inf survives TOML
        tau_max = TAU_MAX
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load(bodies, cable_set=cable_set, tau_max=tau_max)
    assert load(save(robot, tmp_path / "robot.toml")) == robot
    q = initial_pose(bodies)
    assert q.shape == (robot.dof,)
    if robot.dof > MAX_DOF:
        return
    got = float(cablecap.seacm(robot, q))
    dyn = cablecap.dynamics(robot, q)
    m_inv = np.linalg.inv(dyn.M)
    gens, centre = -m_inv @ dyn.L.T, -m_inv @ dyn.G  # A_a(q, 0), eq. (7)
    want = hull_signed_distance(gens, robot.f_min, robot.f_max, centre, np.zeros((1, robot.dof)))
    size = float(np.linalg.norm(gens, axis=0) @ robot.f_max)
    assert np.isfinite(got)
    assert got == pytest.approx(want[0], rel=0, abs=1e-9 * size)


@pytest.mark.skipif(not MORE.is_dir(), reason=f"no {MORE}")
def test_roboy_r_axis_and_8s_neck_duplicate_names() -> None:
    """RoboyLeftArm's four R_AXIS joints keep the file's axes; 8S_neck's two duplicated
    muscle names become unique, every other name as in the file."""
    roboy = MORE / "MCDM" / "RoboyLeftArm" / "RoboyLeftArm_bodies.xml"
    axes = re.findall(r'axis="([^"]+)"', roboy.read_text())
    robot = load(roboy)
    assert [lk.joint for lk in robot.links] == ["R_AXIS"] * 4
    assert [lk.axis for lk in robot.links] == [tuple(map(float, a.split())) for a in axes]
    neck = MORE / "MCDM" / "8S_neck" / "8S_neck_bodies.xml"
    in_file = re.findall(
        r'<cable_ideal[^>]*name="([^"]+)"', neck.with_name("8S_neck_cables.xml").read_text()
    )
    with pytest.warns(CasprWarning, match="duplicate cable names made unique"):
        names = [c.name for c in load(neck).cables]
    assert len(names) == len(in_file) == len(set(names))
    changed = [(a, b) for a, b in zip(in_file, names, strict=True) if a != b]
    assert changed and all(b.startswith(a + "#") for a, b in changed)
    # Every later occurrence of a name, and only those, was renamed.
    assert Counter(a for a, _ in changed) == {
        n: k - 1 for n, k in Counter(in_file).items() if k > 1
    }
