"""Robot model validation, value semantics and the built-in robots' metadata."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

import cablecap
from cablecap import Attachment, Cable, Link, ModelError, Robot
from cablecap.robots import paper_planar, paper_spatial

ROD = ((1 / 12, 0.0, 0.0), (0.0, 1 / 12, 0.0), (0.0, 0.0, 0.0))


def make_links(**changes: object) -> tuple[Link, Link]:
    """Two valid links ("shoulder", "forearm"); ``changes`` are keyword overrides of the
    second link ("forearm")."""
    forearm = {
        "name": "forearm",
        "joint": "R_Y",
        "parent": 1,
        "location": (0.0, 0.0, 1.0),
        "mass": 1.0,
        "com": (0.0, 0.0, 0.5),
        "inertia": ROD,
    }
    forearm.update(changes)
    return (
        Link(
            "shoulder", "R_Y", parent=0, location=(0, 0, 0), mass=1.0, com=(0, 0, 0.5), inertia=ROD
        ),
        Link(**forearm),  # type: ignore[arg-type]
    )


def make_cables() -> tuple[Cable, ...]:
    return (
        Cable("left", (Attachment(0, (-0.5, 0, 0)), Attachment(1, (-0.1, 0, 0.3), "com"))),
        Cable(
            "over",
            (
                Attachment(0, (-1.5, 0, 0)),
                Attachment(1, (-0.1, 0, 0.8)),
                Attachment(2, (-0.1, 0, 0.3), "com"),
            ),
            f_min=1.0,
            f_max=100.0,
        ),
        Cable("right", (Attachment(0, (1.5, 0, 0)), Attachment(2, (0.1, 0, 0.3), "com"))),
    )


def make_robot() -> Robot:
    return Robot("arm", make_links(), make_cables(), gravity=(0.0, 0.0, -9.81))


def test_valid_robot_builds() -> None:
    robot = make_robot()
    assert robot.dof == 2
    assert robot.n_cables == 3
    assert robot.coordinates == ("q1", "q2")
    np.testing.assert_array_equal(robot.f_min, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(robot.f_max, [1.0, 100.0, 1.0])
    assert issubclass(ModelError, ValueError)
    assert issubclass(ModelError, cablecap.CablecapError)


# --------------------------------------------------------------------------------------
# Bad links
# --------------------------------------------------------------------------------------

LINK_ERRORS: dict[str, dict[str, object]] = {
    "unknown joint type": {"joint": "R_W"},
    "negative mass": {"mass": -1.0},
    "zero mass": {"mass": 0.0},
    "NaN mass": {"mass": math.nan},
    "asymmetric inertia": {"inertia": ((0.1, 0.02, 0), (0, 0.1, 0), (0, 0, 0.1))},
    "inertia not 3x3": {"inertia": ((0.1, 0), (0, 0.1))},
    "NaN in inertia": {"inertia": ((0.1, 0, 0), (0, math.nan, 0), (0, 0, 0.1))},
    "NaN in location": {"location": (0.0, math.nan, 1.0)},
    "inf in location": {"location": (0.0, math.inf, 1.0)},
    "location of 2 numbers": {"location": (0.0, 1.0)},
    "NaN in com": {"com": (math.nan, 0.0, 0.5)},
    "q_min above q_max": {"q_min": (1.0,), "q_max": (0.5,)},
    "q_min wrong size": {"q_min": (1.0, 2.0)},
}


@pytest.mark.parametrize("changes", LINK_ERRORS.values(), ids=LINK_ERRORS.keys())
def test_bad_link_raises_model_error_naming_it(changes: dict[str, object]) -> None:
    with pytest.raises(ModelError) as exc:
        make_links(**changes)
    assert "forearm" in str(exc.value)
    assert "shoulder" not in str(exc.value)


#: Inertias no real body has: computed as given (as CASPR does), with a warning naming the link.
LINK_WARNINGS: dict[str, dict[str, object]] = {
    "negative eigenvalue": {"inertia": ((0.1, 0, 0), (0, 0.1, 0), (0, 0, -0.01))},
    "negative eigenvalue, rotated": {
        # eigenvalues -0.01, 0.2, 0.21, with off-diagonal terms
        "inertia": ((0.095, 0.105, 0), (0.105, 0.095, 0), (0, 0, 0.21)),
    },
    "triangle inequality": {"inertia": ((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.3))},
}


@pytest.mark.parametrize("changes", LINK_WARNINGS.values(), ids=LINK_WARNINGS.keys())
def test_non_physical_inertia_warns_naming_the_link(changes: dict[str, object]) -> None:
    with pytest.warns(cablecap.InertiaWarning) as said:
        make_links(**changes)
    assert len(said) == 1 and "forearm" in str(said[0].message)


def test_unknown_joint_type_lists_the_known_ones() -> None:
    with pytest.raises(ModelError, match="R_W") as exc:
        make_links(joint="R_W")
    assert "S_EULER_XYZ" in str(exc.value)


def test_physical_inertias_are_accepted() -> None:
    """The boundary cases that must stay valid: a thin rod (one zero principal moment,
    I1 + I2 = I3) and a non-diagonal, rotated physical inertia."""
    rng = np.random.default_rng(0)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotated = rot @ np.diag([0.2, 0.3, 0.4]) @ rot.T
    for inertia in (ROD, ((0.1, 0, 0), (0, 0.2, 0), (0, 0, 0.3)), 0.5 * (rotated + rotated.T)):
        make_links(inertia=inertia)


@pytest.mark.parametrize("parent", [2, 3], ids=["itself", "later link"])
def test_link_parent_must_be_an_earlier_link(parent: int) -> None:
    links = make_links(parent=parent)
    with pytest.raises(ModelError, match="forearm"):
        Robot("arm", links, make_cables())


def test_link_parent_later_link_in_the_middle() -> None:
    shoulder, forearm = make_links()
    first = Link("hand", "R_Y", parent=2, location=(0, 0, 1), com=(0, 0, 0.1), inertia=ROD)
    with pytest.raises(ModelError, match="hand"):
        Robot("arm", (first, shoulder, forearm), make_cables())


def test_non_link_in_links_raises_model_error() -> None:
    shoulder, _ = make_links()
    with pytest.raises(ModelError, match="link 2"):
        Robot("arm", (shoulder, "forearm"), make_cables())  # type: ignore[arg-type]


def test_duplicate_link_names() -> None:
    shoulder, _ = make_links()
    twin = make_links(name="shoulder")[1]
    with pytest.raises(ModelError, match="shoulder"):
        Robot("arm", (shoulder, twin), make_cables())


# --------------------------------------------------------------------------------------
# Bad cables
# --------------------------------------------------------------------------------------


def test_cable_attached_to_a_missing_link() -> None:
    cable = Cable("stray", (Attachment(0, (0, 0, 0)), Attachment(3, (0, 0, 0.1))))
    with pytest.raises(ModelError, match="stray") as exc:
        Robot("arm", make_links(), (*make_cables(), cable))
    assert "3" in str(exc.value)


def test_cable_attached_to_a_negative_link() -> None:
    cable = Cable("stray", (Attachment(0, (0, 0, 0)), Attachment(-1, (0, 0, 0.1))))
    with pytest.raises(ModelError, match="stray"):
        Robot("arm", make_links(), (*make_cables(), cable))


def _cable(**changes: object) -> Cable:
    kwargs: dict[str, object] = {
        "name": "tendon",
        "attachments": (Attachment(0, (1.0, 0, 0)), Attachment(1, (0.1, 0, 0.5))),
        "f_min": 0.0,
        "f_max": 10.0,
    }
    kwargs.update(changes)
    return Cable(**kwargs)  # type: ignore[arg-type]


CABLE_ERRORS: dict[str, dict[str, object]] = {
    "f_min above f_max": {"f_min": 20.0, "f_max": 10.0},
    "negative f_min": {"f_min": -1.0},
    "NaN f_max": {"f_max": math.nan},
    "infinite f_max": {"f_max": math.inf},
    "one attachment": {"attachments": (Attachment(1, (0.1, 0, 0.5)),)},
    "no attachment": {"attachments": ()},
    "NaN in an attachment": {
        "attachments": (Attachment(0, (1.0, 0, 0)), Attachment(1, (0.1, math.nan, 0.5)))
    },
    "unknown reference": {
        "attachments": (Attachment(0, (1.0, 0, 0)), Attachment(1, (0.1, 0, 0.5), "tip"))
    },
    "not an Attachment": {"attachments": (Attachment(0, (1.0, 0, 0)), (1, (0.1, 0, 0.5)))},
}


@pytest.mark.parametrize("changes", CABLE_ERRORS.values(), ids=CABLE_ERRORS.keys())
def test_bad_cable_raises_model_error_naming_it(changes: dict[str, object]) -> None:
    with pytest.raises(ModelError, match="tendon"):
        _cable(**changes)


def test_f_min_equal_to_f_max_is_allowed() -> None:
    cable = _cable(f_min=5.0, f_max=5.0)
    assert cable.f_min == cable.f_max == 5.0


def test_cable_with_every_attachment_on_the_base() -> None:
    cable = Cable("anchored", (Attachment(0, (0, 0, 0)), Attachment(0, (1, 0, 0))))
    with pytest.raises(ModelError, match="anchored"):
        Robot("arm", make_links(), (*make_cables(), cable))


def test_cable_with_coincident_consecutive_attachments() -> None:
    # (0, 0, 0.8) in the joint frame is (0, 0, 0.3) from the centre of mass at (0, 0, 0.5).
    cable = Cable(
        "knot",
        (
            Attachment(0, (0, 0, 0)),
            Attachment(1, (0, 0, 0.8)),
            Attachment(1, (0, 0, 0.3), "com"),
        ),
    )
    with pytest.raises(ModelError, match="knot"):
        Robot("arm", make_links(), (*make_cables(), cable))


def test_non_cable_in_cables_raises_model_error() -> None:
    with pytest.raises(ModelError):
        Robot("arm", make_links(), (*make_cables(), "tendon"))  # type: ignore[arg-type]


def test_non_integer_attachment_link_is_rejected() -> None:
    with pytest.raises(ModelError, match="tendon"):
        _cable(attachments=(Attachment(0, (1.0, 0, 0)), Attachment(1.7, (0.1, 0, 0.5))))  # type: ignore[arg-type]


def test_duplicate_cable_names() -> None:
    cables = make_cables()
    with pytest.raises(ModelError, match="left"):
        Robot("arm", make_links(), (*cables, cables[0]))


def test_robot_needs_links_and_cables_or_actuators() -> None:
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", (), make_cables())
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", make_links(), ())


def test_bad_gravity_and_coordinates() -> None:
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", make_links(), make_cables(), gravity=(0.0, math.nan, -9.81))
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", make_links(), make_cables(), coordinates=("a",))
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", make_links(), make_cables(), coordinates=("a", "a"))
    with pytest.raises(ModelError, match="arm"):
        Robot("arm", make_links(), make_cables(), periodic=(True,))


# --------------------------------------------------------------------------------------
# Value semantics
# --------------------------------------------------------------------------------------


def test_robot_is_hashable_and_equal_to_a_rebuilt_copy() -> None:
    a, b = make_robot(), make_robot()
    assert a is not b
    assert a == b
    assert hash(a) == hash(b)
    assert len({a, b}) == 1
    assert {a: 1}[b] == 1
    # Lists and numpy arrays are normalised to tuples of floats on construction.
    shoulder, forearm = make_links()
    listy = Link(
        "forearm",
        "R_Y",
        parent=1,
        location=np.array([0.0, 0.0, 1.0]),
        mass=1,
        com=[0, 0, 0.5],
        inertia=np.array(ROD),
    )
    assert listy == forearm
    c = Robot("arm", [shoulder, listy], list(make_cables()), gravity=[0, 0, -9.81])
    assert c == a and hash(c) == hash(a)
    assert a != a.with_gravity((0.0, 0.0, -9.8))


@pytest.mark.parametrize("factory", [paper_planar, paper_spatial])
def test_builtin_robots_are_hashable_and_reproducible(factory: Callable[[], Robot]) -> None:
    assert factory() == factory()
    assert hash(factory()) == hash(factory())


def test_robot_is_frozen() -> None:
    robot = make_robot()
    with pytest.raises(AttributeError):
        robot.gravity = (0.0, 0.0, 0.0)  # type: ignore[misc]


def test_with_force_bounds_scalar() -> None:
    robot = make_robot()
    before = (robot.f_min.copy(), robot.f_max.copy())
    new = robot.with_force_bounds(f_min=2.0, f_max=50.0)
    assert new is not robot
    np.testing.assert_array_equal(new.f_min, [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(new.f_max, [50.0, 50.0, 50.0])
    np.testing.assert_array_equal(robot.f_min, before[0])
    np.testing.assert_array_equal(robot.f_max, before[1])
    assert robot == make_robot()
    # Everything else is carried over.
    assert new.links == robot.links
    assert [c.attachments for c in new.cables] == [c.attachments for c in robot.cables]
    assert [c.name for c in new.cables] == [c.name for c in robot.cables]
    assert new.gravity == robot.gravity
    assert new.coordinates == robot.coordinates
    # Only one bound given: the other is kept.
    only_max = robot.with_force_bounds(f_max=7.0)
    np.testing.assert_array_equal(only_max.f_min, robot.f_min)
    np.testing.assert_array_equal(only_max.f_max, [7.0, 7.0, 7.0])


def test_with_force_bounds_per_cable() -> None:
    robot = make_robot()
    new = robot.with_force_bounds([0.0, 1.0, 2.0], np.array([10.0, 20.0, 30.0]))
    np.testing.assert_array_equal(new.f_min, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(new.f_max, [10.0, 20.0, 30.0])
    assert [c.f_max for c in new.cables] == [10.0, 20.0, 30.0]
    assert robot == make_robot()


def test_with_force_bounds_validates() -> None:
    robot = make_robot()
    with pytest.raises(ModelError, match="arm"):
        robot.with_force_bounds(f_min=[1.0, 2.0])  # 2 values for 3 cables
    with pytest.raises(ModelError, match="left"):
        robot.with_force_bounds(f_min=5.0, f_max=[1.0, 10.0, 10.0])  # f_min > f_max
    with pytest.raises(ModelError, match="left"):
        robot.with_force_bounds(f_min=-1.0)
    assert robot == make_robot()


def test_with_gravity() -> None:
    robot = make_robot()
    new = robot.with_gravity([1.0, 2.0, -3.0])
    assert new is not robot
    assert new.gravity == (1.0, 2.0, -3.0)
    assert all(isinstance(g, float) for g in new.gravity)
    assert robot.gravity == (0.0, 0.0, -9.81)
    assert new.links == robot.links and new.cables == robot.cables
    with pytest.raises(ModelError):
        robot.with_gravity((0.0, 0.0))
    with pytest.raises(ModelError):
        robot.with_gravity((0.0, 0.0, math.nan))


# --------------------------------------------------------------------------------------
# Built-in robots: coordinates, units, periodicity
# --------------------------------------------------------------------------------------


def test_paper_planar_metadata() -> None:
    robot = paper_planar()
    assert robot.dof == 2
    assert robot.n_cables == 4
    assert robot.coordinates == ("q1", "q2")
    assert robot.units == ("rad", "rad")
    assert robot.periodic == (True, True)
    assert robot.gravity == (0.0, 0.0, -9.81)
    np.testing.assert_array_equal(robot.f_min, np.zeros(4))
    np.testing.assert_array_equal(robot.f_max, np.full(4, 250.0))


def test_paper_spatial_metadata() -> None:
    robot = paper_spatial()
    assert robot.dof == 6
    assert robot.n_cables == 7
    assert robot.coordinates == ("x", "y", "z", "a", "b", "c")
    assert robot.units == ("m", "m", "m", "rad", "rad", "rad")
    assert robot.periodic == (False, False, False, True, True, True)
    np.testing.assert_array_equal(robot.f_max, np.full(7, 1000.0))


def test_attachment_points_resolve_com_references() -> None:
    robot = paper_planar()
    points = robot.attachment_points()
    # Cable 1: base (-0.5, 0, 0) to link 1 at (-0.1, 0, 0.3) from the com (0, 0, 0.5).
    assert points[0] == ((0, (-0.5, 0.0, 0.0)), (1, (-0.1, 0.0, 0.8)))
