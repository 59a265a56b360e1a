"""Property-based tests of the model loaders: random robots round-trip through TOML, and
corrupted files fail only with the project's own errors (hypothesis)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import cablecap
from cablecap import Attachment, Cable, CablecapError, Link, ModelError, Robot
from cablecap.joints import JOINT_TYPES
from cablecap.modelfile import dumps, load, save

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite)


@st.composite
def inertias(draw):
    """Physical inertias: R diag(I) R^T with principal moments obeying the triangle rule."""
    a, b = draw(st.floats(0.01, 2)), draw(st.floats(0.01, 2))
    c = draw(st.floats(abs(a - b), a + b))
    angle = draw(st.floats(-np.pi, np.pi))
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    m = rot @ np.diag([a, b, c]) @ rot.T
    return tuple(tuple(float(v) for v in row) for row in (m + m.T) / 2)


@st.composite
def any_link(draw, k: int) -> Link:
    """Link k on a random joint type; R_AXIS / P_AXIS get a random non-zero axis."""
    joint = draw(st.sampled_from(sorted(JOINT_TYPES)))
    axis = None
    if JOINT_TYPES[joint].needs_axis:
        axis = draw(vec3.filter(lambda v: max(abs(x) for x in v) > 1e-3))
    return Link(
        f"link {k}",
        joint,
        parent=draw(st.integers(0, k - 1)),
        location=draw(vec3),
        mass=draw(st.floats(0.1, 10)),
        com=draw(vec3),
        inertia=draw(inertias()),
        axis=axis,
    )


@st.composite
def robots(draw):
    n = draw(st.integers(1, 3))
    links = tuple(draw(any_link(k)) for k in range(1, n + 1))
    cables = []
    for i in range(draw(st.integers(1, 4))):
        k = draw(st.integers(2, 3))
        path = [Attachment(0, draw(vec3))] + [
            Attachment(draw(st.integers(1, n)), draw(vec3), draw(st.sampled_from(["joint", "com"])))
            for _ in range(k - 1)
        ]
        lo = draw(st.floats(0, 100))
        cables.append(Cable(f"cable {i}", tuple(path), lo, lo + draw(st.floats(0, 500))))
    name = draw(st.text("abcxyz -", min_size=1, max_size=12))
    try:
        return Robot(name, links, tuple(cables), gravity=draw(vec3))
    except ModelError as err:
        # Two consecutive attachments drawn at the same point of one link (e.g. both at
        # its origin) are rightly refused; that is not the round trip under test.
        assume("coincide" not in str(err))
        raise


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robots())
def test_random_robots_round_trip(robot: Robot) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = save(robot, Path(tmp) / "r.toml")
        assert load(path) == robot


BASE = dumps(cablecap.robots.paper_planar())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_corrupted_toml_fails_cleanly(data) -> None:
    text = BASE
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(text) - 1))
        j = data.draw(st.integers(i, min(len(text), i + 12)))
        text = text[:i] + data.draw(st.text(max_size=6)) + text[j:]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "r.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            load(path)
        except CablecapError as exc:
            assert str(exc)  # a message, naming the file or the culprit
