"""Tests of cablecap.sets against the 2^m-corner convex-hull oracle and exact certificates."""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial import ConvexHull

from cablecap._errors import InputError
from cablecap.sets import (
    Facets,
    contains,
    distance_to_zonotope,
    facet_directions,
    facets,
    facets_kernel,
    signed_distance,
    signed_distance_kernel,
    support,
    vertices,
)
from cablecap.sets._kernels import FALLBACK_BATCH, _directions_jit, _fast_jit
from oracles import hull_facets, hull_signed_distance

RTOL = 1e-9


def random_zonotope(rng, d, m):
    generators = rng.normal(size=(d, m))
    lower = rng.uniform(-1.0, 0.5, size=m)
    upper = lower + rng.uniform(0.2, 2.0, size=m)
    return generators, lower, upper, rng.normal(size=d)


def scale(generators, lower, upper, center):
    reach = np.linalg.norm(generators, axis=0) * np.maximum(abs(lower), abs(upper))
    return np.linalg.norm(center) + reach.sum()


def corners(generators, lower, upper, center):
    choices = np.array(list(itertools.product(*zip(lower, upper, strict=True))))
    return center + choices @ generators.T


def midpoint(generators, lower, upper, center):
    return center + generators @ ((lower + upper) / 2)


def sample_points(rng, generators, lower, upper, center):
    """Points near the centre, inside, around the boundary and far away."""
    d, m = generators.shape
    mid = midpoint(generators, lower, upper, center)
    size = scale(generators, lower, upper, center)
    inner = center + rng.uniform(lower, upper, size=(10, m)) @ generators.T
    corner = center + np.where(rng.random((6, m)) < 0.5, lower, upper) @ generators.T
    ratios = np.array([0.5, 0.95, 0.999, 1.001, 1.05, 1.5])[:, None]
    rim = mid + ratios * (corner - mid)
    far = mid + 10 * size * rng.normal(size=(4, d))
    near = mid + 1e-3 * size * rng.normal(size=(4, d))
    return np.concatenate([inner, rim, far, near])


def assert_same_facets(found, generators, lower, upper, center):
    """Every hull facet is a valid facet with the same offset, and vice versa."""
    size = scale(generators, lower, upper, center)
    normals, offsets = hull_facets(generators, lower, upper, center)
    mine = found.normals[found.valid]
    mine_offsets = found.offsets[found.valid]
    # Unit normals: a cosine within 1e-12 of one is an angle below 1.5e-6.
    match = normals @ mine.T > 1 - 1e-12
    assert match.any(axis=1).all(), "a hull facet is missing"
    assert match.any(axis=0).all(), "a facet is not a hull facet"
    hull, own = np.nonzero(match)
    np.testing.assert_allclose(offsets[hull], mine_offsets[own], rtol=0, atol=RTOL * size)


# ---------------------------------------------------------------------------------------------
# Agreement with the convex-hull oracle
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", range(2, 7))
def test_matches_hull_oracle(d):
    """m = d .. d+3 random generators, in one batch padded to d+3 columns.

    Padding columns are random generators pinned at a random value (lower == upper): they
    shift the centre and must contribute no facet. The last member, m = d+3, is unpadded.
    """
    rng = np.random.default_rng(d)
    width = d + 3
    members, padded = [], []
    for m in range(d, width + 1):
        generators, lower, upper, center = random_zonotope(rng, d, m)
        pad = rng.normal(size=(d, width - m))
        pinned = rng.uniform(-1.0, 1.0, size=width - m)
        members.append((generators, lower, upper, center + pad @ pinned))
        padded.append(
            (np.hstack([generators, pad]), np.r_[lower, pinned], np.r_[upper, pinned], center)
        )
    batch = [np.stack(arrays) for arrays in zip(*padded, strict=True)]
    points = np.stack([sample_points(rng, *zonotope) for zonotope in members])
    found = facets(*batch)
    got = signed_distance(found, points)
    assert not found.flat.any()
    np.testing.assert_array_equal(distance_to_zonotope(*batch, points), got)
    for k, zonotope in enumerate(members):
        assert_same_facets(Facets(found.normals[k], found.offsets[k], found.valid[k]), *zonotope)
        expected = hull_signed_distance(*zonotope, points[k])
        np.testing.assert_allclose(got[k], expected, rtol=0, atol=RTOL * scale(*zonotope))
        # The sample must exercise both sides of the boundary for the comparison to mean much.
        assert (got[k] > 0).any() and (got[k] < 0).any()


def test_distance_is_euclidean_inside_a_box():
    # Axis-aligned box [0, 2] x [0, 4]: inside, the distance to the nearest side.
    box = facets(np.eye(2), [0.0, 0.0], [2.0, 4.0])
    got = signed_distance(box, [[1.0, 1.0], [0.5, 2.0], [3.0, 2.0], [1.0, -1.0]])
    np.testing.assert_allclose(got, [1.0, 0.5, -1.0, -1.0], atol=1e-14)


# ---------------------------------------------------------------------------------------------
# Certificates
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("d", "m"), [(2, 4), (3, 5), (4, 6), (5, 7)])
def test_facet_certificates(d, m):
    rng = np.random.default_rng(d * m)
    zonotope = random_zonotope(rng, d, m)
    generators, lower, upper, center = zonotope
    size = scale(*zonotope)
    found = facets(*zonotope)
    normals, offsets = found.normals[found.valid], found.offsets[found.valid]
    reach = corners(*zonotope) @ normals.T
    assert (reach <= offsets + RTOL * size).all(), "a corner violates a facet"
    assert (reach.max(axis=0) >= offsets - RTOL * size).all(), "a facet touches no corner"
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-14)
    radius = (upper - lower) / 2
    alternative = normals @ midpoint(*zonotope) + np.abs(normals @ generators) @ radius
    np.testing.assert_allclose(offsets, alternative, rtol=0, atol=1e-12 * size)
    np.testing.assert_allclose(support(*zonotope, normals), offsets, rtol=0, atol=1e-12 * size)


def test_support_of_unnormalised_directions_is_homogeneous():
    rng = np.random.default_rng(3)
    zonotope = random_zonotope(rng, 3, 5)
    directions = rng.normal(size=(8, 3))
    np.testing.assert_allclose(
        support(*zonotope, 2.5 * directions), 2.5 * support(*zonotope, directions), rtol=1e-13
    )
    expected = (corners(*zonotope) @ directions.T).max(axis=0)
    np.testing.assert_allclose(support(*zonotope, directions), expected, rtol=1e-12)


def test_invalid_rows_are_zero_and_finite():
    rng = np.random.default_rng(4)
    generators, lower, upper, center = random_zonotope(rng, 3, 5)
    generators[:, 1] = generators[:, 0]
    found = facets(generators, lower, upper, center)
    assert np.isfinite(found.normals).all() and np.isfinite(found.offsets).all()
    assert (found.normals[~found.valid] == 0).all()


# ---------------------------------------------------------------------------------------------
# Degenerate generators
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("copy", ["duplicate", "scaled", "negated", "two pairs", "nearly"])
@pytest.mark.parametrize("d", [2, 3, 4])
def test_parallel_generators_match_oracle(d, copy):
    rng = np.random.default_rng(d)
    generators, lower, upper, center = random_zonotope(rng, d, d)
    extra = {
        "duplicate": np.stack([generators[:, 0], rng.normal(size=d)], axis=1),
        "scaled": np.stack([3.0 * generators[:, 0], rng.normal(size=d)], axis=1),
        "negated": np.stack([-0.5 * generators[:, 0], rng.normal(size=d)], axis=1),
        "two pairs": np.stack([generators[:, 0], 2.0 * generators[:, 1]], axis=1),
        # 1e-4 rad apart: a thin but genuine facet, which the degeneracy mask must keep.
        "nearly": np.stack([generators[:, 0] + 1e-4 * rng.normal(size=d), rng.normal(size=d)], 1),
    }[copy]
    generators = np.concatenate([generators, extra], axis=1)
    k = extra.shape[1]
    lower = np.r_[lower, rng.uniform(-1.0, 0.0, k)]
    upper = np.r_[upper, lower[-k:] + rng.uniform(0.5, 1.0, k)]
    zonotope = generators, lower, upper, center
    found = facets(*zonotope)
    assert not found.flat
    if d > 2 and copy != "nearly":
        # Subsets of parallel columns span no hyperplane; they must be masked, not NaN.
        assert not found.valid[: len(found.valid) - 2 * d].all()
    assert_same_facets(found, *zonotope)
    points = sample_points(rng, *zonotope)
    np.testing.assert_allclose(
        signed_distance(found, points),
        hull_signed_distance(*zonotope, points),
        rtol=0,
        atol=RTOL * scale(*zonotope),
    )


def test_zero_range_generator_adds_no_facets():
    rng = np.random.default_rng(5)
    generators, lower, upper, center = random_zonotope(rng, 3, 5)
    upper[2] = lower[2]
    zonotope = generators, lower, upper, center
    # Qhull sees the same corners twice; subsets containing the pinned generator would give
    # supporting planes that are not facets, and they must not count.
    assert_same_facets(facets(*zonotope), *zonotope)
    points = sample_points(rng, *zonotope)
    np.testing.assert_allclose(
        distance_to_zonotope(*zonotope, points),
        hull_signed_distance(*zonotope, points),
        rtol=0,
        atol=RTOL * scale(*zonotope),
    )


def flat_zonotope(rng, d, rank, m):
    basis = np.linalg.qr(rng.normal(size=(d, d)))[0]
    generators = basis[:, :rank] @ rng.normal(size=(rank, m))
    lower = rng.uniform(-1.0, 0.0, size=m)
    upper = lower + rng.uniform(0.5, 1.5, size=m)
    return (generators, lower, upper, rng.normal(size=d)), basis[:, rank:]


@pytest.mark.parametrize(("d", "rank", "m"), [(2, 1, 4), (3, 2, 5), (3, 1, 5), (4, 2, 6)])
def test_flat_sets(d, rank, m):
    rng = np.random.default_rng(10 * d + rank)
    zonotope, normal_space = flat_zonotope(rng, d, rank, m)
    generators, lower, upper, center = zonotope
    size = scale(*zonotope)
    found = facets(*zonotope)
    assert found.flat
    mid = midpoint(*zonotope)
    cloud = corners(*zonotope)
    members = center + rng.uniform(lower, upper, size=(6, m)) @ generators.T
    members = np.concatenate([members, cloud[:4]])
    # The corner furthest along an in-hull direction is on the relative boundary, and Z is
    # symmetric about its midpoint: pushing that corner away from it leaves Z, not the hull.
    top = cloud[np.argmax(cloud @ generators[:, 0])]
    beyond = mid + np.array([[1.01], [1.5]]) * (top - mid)
    # Off the hull by far more, or by a little more, than the tolerance (1e-9 relative).
    off = members + np.array([1e-3, 1e-7])[:, None, None] * size * normal_space[:, 0]
    off = off.reshape(-1, d)
    grazing = members + 1e-12 * size * normal_space[:, 0]
    points = np.concatenate([members, grazing, beyond, off])

    distance = signed_distance(found, points)
    assert (distance <= 0).all()
    assert (distance[-len(off) :] < -1e-8 * size).all()
    inside = contains(*zonotope, points)
    expected = np.r_[np.ones(2 * len(members)), np.zeros(len(beyond) + len(off))].astype(bool)
    np.testing.assert_array_equal(inside, expected)


def test_pinned_bounds_make_a_flat_set():
    # Full-rank generators, but one range is zero: the set is a parallelogram in space.
    generators = np.eye(3)
    lower, upper = np.array([0.0, 0.0, 0.5]), np.array([1.0, 1.0, 0.5])
    found = facets(generators, lower, upper)
    assert found.flat
    points = [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 0.5, 0.6]]
    assert (signed_distance(found, points) <= 0).all()
    np.testing.assert_array_equal(contains(generators, lower, upper, None, points), [1, 0, 0])


def test_all_zero_generators_are_a_point():
    generators = np.zeros((3, 5))
    lower, upper, center = -np.ones(5), np.ones(5), np.array([1.0, 2.0, 3.0])
    found = facets(generators, lower, upper, center)
    assert np.isfinite(found.normals).all() and np.isfinite(found.offsets).all()
    assert found.flat
    points = np.array([center, center + [0.0, 0.0, 0.5]])
    np.testing.assert_allclose(signed_distance(found, points), [0.0, -0.5], atol=1e-15)
    np.testing.assert_array_equal(contains(generators, lower, upper, center, points), [1, 0])


def test_every_subset_below_threshold_still_bounds_the_set():
    # Columns within ~1e-6 of one axis in R^4: every 3-subset spans a volume ~1e-12, below
    # rtol, yet no singular value is below rtol times the largest. Treated as flat, not empty.
    rng = np.random.default_rng(13)
    generators = np.diag([1.0, 1e-6, 1e-6, 1e-6]) @ rng.normal(size=(4, 6))
    lower, upper = -np.ones(6), np.ones(6)
    found = facets(generators, lower, upper)
    assert not found.valid[: -2 * 4].any()
    assert found.flat
    points = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    distance = signed_distance(found, points)
    assert np.isfinite(distance).all()
    assert distance[2] < 0
    np.testing.assert_array_equal(contains(generators, lower, upper, None, points), [1, 0, 0])


def test_fewer_generators_than_a_facet_needs():
    # d = 3 with one generator: no 2-subset exists, only null directions describe the segment.
    generators = np.array([[1.0], [0.0], [0.0]])
    found = facets(generators, [-1.0], [1.0])
    assert found.normals.shape == (2 * 0 + 2 * 3, 3)
    points = [[0.5, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.1, 0.0]]
    np.testing.assert_allclose(signed_distance(found, points), [0.0, 0.0, -0.1], atol=1e-15)
    np.testing.assert_array_equal(contains(generators, [-1.0], [1.0], None, points), [1, 0, 0])


# ---------------------------------------------------------------------------------------------
# d = 1
# ---------------------------------------------------------------------------------------------


def test_one_dimension():
    generators = np.array([[2.0, -1.0, 0.5]])
    lower, upper, center = np.array([0.0, -1.0, 1.0]), np.array([1.0, 2.0, 3.0]), [1.0]
    # Z = 1 + [0, 2] + [-2, 1] + [0.5, 1.5] = [-0.5, 5.5]
    found = facets(generators, lower, upper, center)
    assert found.normals.shape == (2 + 2, 1)
    assert not found.flat
    points = np.array([[-0.5], [3.0], [5.0], [6.0], [-2.0]])
    np.testing.assert_allclose(signed_distance(found, points), [0.0, 2.5, 0.5, -0.5, -1.5])
    np.testing.assert_array_equal(
        contains(generators, lower, upper, center, points), [1, 1, 1, 0, 0]
    )
    np.testing.assert_allclose(vertices(generators, lower, upper, center), [[-0.5], [5.5]])


def test_one_dimension_point():
    found = facets([[0.0, 1.0]], [1.0, 2.0], [3.0, 2.0], [1.0])
    assert found.flat
    np.testing.assert_allclose(signed_distance(found, [[3.0], [3.5]]), [0.0, -0.5])
    np.testing.assert_array_equal(
        contains([[0.0, 1.0]], [1.0, 2.0], [3.0, 2.0], [1.0], [[3.0], [3.5]]), [1, 0]
    )


# ---------------------------------------------------------------------------------------------
# Batching
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("batch", [(), (4,), (2, 3)])
def test_batch_equals_loop(batch):
    rng = np.random.default_rng(len(batch))
    d, m = 3, 5
    generators = rng.normal(size=(*batch, d, m))
    lower = rng.uniform(-1.0, 0.0, size=(*batch, m))
    upper = lower + rng.uniform(0.5, 1.5, size=(*batch, m))
    center = rng.normal(size=(*batch, d))
    points = 2 * rng.normal(size=(*batch, 7, d))
    if batch:
        # A flat member must take the LP path inside the batch.
        generators[(0,) * len(batch)][2] = 0.0
    found = facets(generators, lower, upper, center)
    distance = signed_distance(found, points)
    inside = contains(generators, lower, upper, center, points)
    assert found.normals.shape == (*batch, 2 * 10 + 2 * 3, d)
    assert distance.shape == inside.shape == (*batch, 7)
    for index in np.ndindex(*batch):
        args = generators[index], lower[index], upper[index], center[index]
        one = facets(*args)
        np.testing.assert_allclose(found.normals[index], one.normals, atol=1e-14)
        np.testing.assert_allclose(found.offsets[index], one.offsets, atol=1e-14)
        np.testing.assert_array_equal(found.valid[index], one.valid)
        np.testing.assert_allclose(distance[index], signed_distance(one, points[index]))
        np.testing.assert_array_equal(inside[index], contains(*args, points[index]))


def test_batch_axes_broadcast():
    rng = np.random.default_rng(11)
    generators = rng.normal(size=(3, 2, 4))  # batch (3,)
    lower, upper = -np.ones(4), np.ones(4)  # unbatched
    center = rng.normal(size=(5, 1, 2))  # batch (5, 1)
    points = rng.normal(size=(6, 2))  # unbatched
    distance = distance_to_zonotope(generators, lower, upper, center, points)
    inside = contains(generators, lower, upper, center, points)
    assert distance.shape == inside.shape == (5, 3, 6)
    for i, j in np.ndindex(5, 3):
        expected = distance_to_zonotope(generators[j], lower, upper, center[i, 0], points)
        np.testing.assert_allclose(distance[i, j], expected, atol=1e-14)
        np.testing.assert_array_equal(
            inside[i, j], contains(generators[j], lower, upper, center[i, 0], points)
        )


def test_kernels_jit_and_vmap():
    rng = np.random.default_rng(12)
    generators = rng.normal(size=(4, 3, 5))
    lower, upper = -np.ones((4, 5)), np.ones((4, 5))
    center = rng.normal(size=(4, 3))
    points = rng.normal(size=(4, 6, 3))

    def one(g, lo, hi, c, p):
        return signed_distance_kernel(*facets_kernel(g, lo, hi, c), p)

    with jax.enable_x64(True):
        mapped = jax.jit(jax.vmap(one))(
            *map(jnp.asarray, (generators, lower, upper, center)), jnp.asarray(points)
        )
        assert mapped.dtype == jnp.float64
    expected = distance_to_zonotope(generators, lower, upper, center, points)
    np.testing.assert_allclose(np.asarray(mapped), expected, atol=1e-13)


def same_up_to_sign(a, b, atol):
    """Rows of ``a`` and ``b`` (..., C, d) equal up to a sign per row (zero rows included)."""
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, atol=atol)


@pytest.mark.parametrize("d", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("extra", [0, 1, 2])
def test_householder_directions_equal_the_minors(d, extra):
    """The normals of one Householder QR for m = d, d + 1 (and those of the minors for
    m > d + 1) are the generalized cross products of all minors (same rows, same
    validity); none of these sets is flat, and the QR certifies that without an SVD, except
    for the sets with a zero generator, which the general kernel decides."""
    rng = np.random.default_rng(40 + 2 * d + extra)
    extents = rng.normal(size=(50, d, d + extra)) * rng.uniform(0.1, 10.0, size=(50, 1, d + extra))
    if extra:  # a zero generator (m = d would then be flat): subsets holding it are degenerate
        extents[:5, :, 0] = 0.0
    with jax.enable_x64(True):
        _, trusted = _fast_jit(jnp.asarray(extents), 1e-10)
        cross, valid, null, null_valid = facet_directions(jnp.asarray(extents), 1e-10)
        ref_cross, ref_valid, _, ref_null_valid = _directions_jit(jnp.asarray(extents), 1e-10)
    assert np.asarray(trusted)[5 if extra else 0 :].all()
    assert not extra or not np.asarray(trusted)[:5].any()
    np.testing.assert_array_equal(np.asarray(valid), np.asarray(ref_valid))
    same_up_to_sign(np.asarray(cross), np.asarray(ref_cross), atol=1e-12)
    assert not np.asarray(ref_null_valid).any() and not np.asarray(null_valid).any()
    assert not np.asarray(null).any()


def test_untrusted_sets_fall_back_to_the_general_kernel():
    """A batch of d = 3, m = 4 sets mixing well-conditioned, flat (rank 2), nearly flat and
    non-finite ones, more of them than one fallback call holds: every set gets exactly what
    the general kernel gives it alone, and the full-dimensional ones match the hull."""
    rng = np.random.default_rng(77)
    d, m, n = 3, 4, 3 * FALLBACK_BATCH + 17
    extents = rng.normal(size=(n, d, m))
    kind = rng.integers(0, 3, size=n)  # 0 fine, 1 flat, 2 nearly flat
    flat_basis = np.linalg.qr(rng.normal(size=(n, d, d)))[0][..., :2]
    flat = np.einsum("nij,njm->nim", flat_basis, rng.normal(size=(n, 2, m)))
    extents[kind == 1] = flat[kind == 1]
    nearly = flat + 1e-9 * rng.normal(size=(n, d, m))
    extents[kind == 2] = nearly[kind == 2]
    extents[5] = np.nan
    order = rng.permutation(n)
    with jax.enable_x64(True):
        got = facet_directions(jnp.asarray(extents))
        shuffled = facet_directions(jnp.asarray(extents[order]))
        _, trusted = _fast_jit(jnp.asarray(extents), 1e-10)
        alone = [_directions_jit(jnp.asarray(e), 1e-10) for e in extents]
    trusted = np.asarray(trusted)
    assert not trusted[kind > 0].any() and not trusted[5]
    assert (~trusted).sum() > FALLBACK_BATCH  # at least two fallback calls
    # Bit for bit whatever shares the call (cablecap.store relies on it).
    for part, other in zip(got, shuffled, strict=True):
        np.testing.assert_array_equal(np.asarray(part)[order], np.asarray(other))
    for i in np.flatnonzero(~trusted):
        for part, ref in zip(got, alone[i], strict=True):
            np.testing.assert_allclose(np.asarray(part[i]), np.asarray(ref), rtol=0, atol=1e-14)
    for i in np.flatnonzero(trusted)[:10]:
        zonotope = (extents[i], np.zeros(m), np.ones(m), np.zeros(d))
        assert_same_facets(facets(*zonotope), *zonotope)


# ---------------------------------------------------------------------------------------------
# Vertices
# ---------------------------------------------------------------------------------------------


def same_rows(a, b, atol):
    assert len(a) == len(b)
    gap = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    assert (gap.min(axis=0) < atol).all() and (gap.min(axis=1) < atol).all()


@pytest.mark.parametrize("m", [2, 3, 6])
def test_polygon_vertices_ccw(m):
    rng = np.random.default_rng(m)
    zonotope = random_zonotope(rng, 2, m)
    got = vertices(*zonotope)
    cloud = corners(*zonotope)
    same_rows(got, cloud[ConvexHull(cloud).vertices], 1e-12)
    edges = np.roll(got, -1, axis=0) - got
    turns = (
        edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1]
        - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    )
    assert (turns > 0).all(), "not strictly convex counter-clockwise"


def test_polygon_with_parallel_generators_has_no_mid_edge_vertices():
    generators = np.array([[1.0, 2.0, 0.0, -1.0], [0.0, 0.0, 1.0, 0.0]])
    got = vertices(generators, np.zeros(4), np.ones(4))
    same_rows(got, np.array([[-1.0, 0.0], [3.0, 0.0], [3.0, 1.0], [-1.0, 1.0]]), 1e-14)


@pytest.mark.parametrize("m", [3, 5, 7])
def test_polyhedron_vertices(m):
    rng = np.random.default_rng(20 + m)
    zonotope = random_zonotope(rng, 3, m)
    got = vertices(*zonotope)
    cloud = corners(*zonotope)
    same_rows(got, cloud[ConvexHull(cloud).vertices], 1e-12)
    assert len(got) == m * m - m + 2  # generic zonotope in R^3


def test_flat_vertices_in_space():
    rng = np.random.default_rng(30)
    zonotope, _ = flat_zonotope(rng, 3, 2, 5)
    got = vertices(*zonotope)
    cloud = corners(*zonotope)
    plane = np.linalg.svd(zonotope[0])[0][:, :2]
    expected = cloud[ConvexHull(cloud @ plane).vertices]
    same_rows(got, expected, 1e-12)
    segment, _ = flat_zonotope(rng, 3, 1, 3)
    assert vertices(*segment).shape == (2, 3)
    assert vertices(np.zeros((2, 3)), np.zeros(3), np.ones(3), [1.0, 2.0]).tolist() == [[1, 2]]


# ---------------------------------------------------------------------------------------------
# Bad input and dtypes
# ---------------------------------------------------------------------------------------------

G3 = np.eye(3)
LO, HI = np.zeros(3), np.ones(3)


@pytest.mark.parametrize(
    ("call", "culprit"),
    [
        (lambda: facets(np.ones(3), LO, HI), "generators"),
        (lambda: facets(np.ones((0, 3)), LO, HI), "generators"),
        (lambda: facets(G3, np.zeros(2), HI), "lower"),
        (lambda: facets(G3, LO, np.ones(4)), "upper"),
        (lambda: facets(G3, LO, HI, np.zeros(2)), "center"),
        (lambda: facets(G3, np.array([0.0, 2.0, 0.0]), HI), "lower > upper"),
        (lambda: facets(G3, [0.0, np.nan, 0.0], HI), "lower"),
        (lambda: facets(G3, LO, [1.0, np.inf, 1.0]), "upper"),
        (lambda: facets(np.full((3, 3), np.nan), LO, HI), "generators"),
        (lambda: facets(np.ones((2, 3, 3)), np.zeros((3, 3)), np.ones((3, 3))), "broadcast"),
        (lambda: facets(G3, ["a", "b", "c"], HI), "lower"),
        (lambda: signed_distance(facets(G3, LO, HI), np.zeros((4, 2))), "points"),
        (lambda: signed_distance(facets(G3, LO, HI), np.zeros(3)), "points"),
        (lambda: signed_distance(facets(G3, LO, HI), [[np.nan, 0.0, 0.0]]), "points"),
        (lambda: contains(G3, LO, HI, None, np.zeros((4, 2))), "points"),
        (lambda: contains(G3, HI, LO, None, np.zeros((4, 3))), "lower > upper"),
        (lambda: support(G3, LO, HI, None, np.zeros((4, 2))), "directions"),
        (lambda: vertices(np.ones((2, 3, 3)), LO, HI), "single"),
        (lambda: vertices(G3, np.zeros((2, 3)), np.ones((2, 3))), "single"),
        (lambda: vertices(np.eye(4), np.zeros(4), np.ones(4)), "d <= 3"),
    ],
)
def test_bad_input_raises(call, culprit):
    with pytest.raises(InputError, match=culprit):
        call()


def test_float64_throughout():
    rng = np.random.default_rng(40)
    zonotope = tuple(np.asarray(a, dtype=np.float32) for a in random_zonotope(rng, 3, 4))
    points = rng.normal(size=(5, 3)).astype(np.float32)
    found = facets(*zonotope)
    assert isinstance(found, Facets)
    for array in (
        found.normals,
        found.offsets,
        signed_distance(found, points),
        support(*zonotope, points),
        vertices(*zonotope),
    ):
        assert isinstance(array, np.ndarray)
        assert array.dtype == np.float64
    assert found.valid.dtype == np.bool_
    inside = contains(*zonotope, points)
    assert isinstance(inside, np.ndarray) and inside.dtype == np.bool_


# ---------------------------------------------------------------------------------------------
# Properties
# ---------------------------------------------------------------------------------------------


def _subset_volumes(generators: np.ndarray) -> list[float]:
    """Sine-volumes of every (d-1)-subset of the unit generators (zero columns give 0)."""
    d, m = generators.shape
    size = np.linalg.norm(generators, axis=0)
    unit = generators / np.where(size > 0, size, 1.0)
    out = []
    for subset in itertools.combinations(range(m), d - 1):
        # The product of the singular values, which SVD gets to ~eps absolute (a Gram
        # determinant 1 - cos^2 would lose a volume of 1e-10 to rounding).
        out.append(float(np.prod(np.linalg.svd(unit[:, list(subset)], compute_uv=False))))
    return out


def test_near_degenerate_subsets_are_invariant_to_their_conditioning() -> None:
    """The example hypothesis found with seed 8: two generators 2.4e-11 apart in direction,
    a sine-volume of 1.3e-10 (just above rtol). The facet they span is kept, and its normal
    carries ~eps / volume relative error, so a permutation of the generators moves the
    distance by ~1e-6 relative, not 1e-12: within that bound, never beyond."""
    g = np.array(
        [
            [0.0, 2.36472143e-11, 0.125, 0.125],
            [0.125, 0.125, 0.0, 0.125],
            [0.125, 0.125, 0.125, 0.125],
        ]
    )
    lo, hi, c = np.array([0.0, 0.0, 1.0, 0.0]), np.array([1.0, 1.0, 2.0, 1.0]), np.zeros(3)
    p = np.zeros((1, 3))
    volume = min(v for v in _subset_volumes(g) if v > 0)
    assert 1e-10 < volume < 1e-9
    base = distance_to_zonotope(g, lo, hi, c, p)
    for perm in itertools.permutations(range(4)):
        got = distance_to_zonotope(g[:, perm], lo[list(perm)], hi[list(perm)], c, p)
        np.testing.assert_allclose(got, base, rtol=10 * np.finfo(float).eps / volume)


@st.composite
def zonotopes_and_points(draw):
    d = draw(st.integers(2, 3))
    m = draw(st.integers(d, d + 2))
    unit = st.floats(-1.0, 1.0, allow_nan=False)
    generators = draw(arrays(np.float64, (d, m), elements=unit))
    singular = np.linalg.svd(generators, compute_uv=False)
    assume(singular[-1] > 1e-2 * singular[0])
    # Facets from nearly parallel generators (a subset's sine-volume just above rtol) are
    # ill-conditioned: their normals carry ~eps / volume relative error, so exact
    # permutation invariance cannot hold there (seed 8 drew volumes of 1.3e-10; see
    # test_near_degenerate_subsets_are_invariant_to_their_conditioning).
    assume(all(v == 0.0 or v > 1e-6 for v in _subset_volumes(generators)))
    lower = draw(arrays(np.float64, m, elements=unit))
    width = draw(arrays(np.float64, m, elements=st.floats(0.1, 1.0)))
    center = draw(arrays(np.float64, d, elements=unit))
    points = draw(arrays(np.float64, (4, d), elements=st.floats(-3.0, 3.0)))
    permutation = draw(st.permutations(range(m)))
    return (generators, lower, lower + width, center), points, list(permutation)


@settings(max_examples=60, deadline=None)
@given(zonotopes_and_points())
def test_sign_agrees_with_contains_and_is_permutation_invariant(case):
    (generators, lower, upper, center), points, permutation = case
    size = scale(generators, lower, upper, center)
    distance = distance_to_zonotope(generators, lower, upper, center, points)
    inside = contains(generators, lower, upper, center, points)
    clear = np.abs(distance) > 1e-6 * size
    np.testing.assert_array_equal(inside[clear], distance[clear] > 0)
    shuffled = distance_to_zonotope(
        generators[:, permutation], lower[permutation], upper[permutation], center, points
    )
    np.testing.assert_allclose(shuffled, distance, rtol=0, atol=1e-12 * size)


@pytest.mark.parametrize("factor", [3e-258, 2.0**-600, 1e-160, 1e150, 1e250])
def test_distance_and_containment_are_scale_invariant(factor: float) -> None:
    """The case that once failed CI: hypothesis drew generators of size 3e-258, whose
    squares underflow, and the sign of the distance disagreed with ``contains``. Scaling a
    zonotope and its points by any factor scales the distance by it (to rounding) and keeps
    containment, down to 3e-258 and up to 1e250."""
    rng = np.random.default_rng(258)
    for d, m in ((2, 3), (3, 4), (3, 5)):
        g = rng.uniform(-1, 1, (d, m))
        lo = rng.uniform(-1, 1, m)
        hi = lo + rng.uniform(0.1, 1, m)
        c = rng.uniform(-1, 1, d)
        p = rng.uniform(-3, 3, (6, d))
        want = distance_to_zonotope(g, lo, hi, c, p)
        got = distance_to_zonotope(g * factor, lo, hi, c * factor, p * factor)
        np.testing.assert_allclose(got / factor, want, rtol=1e-9, atol=1e-12)
        inside = contains(g * factor, lo, hi, c * factor, p * factor)
        clear = np.abs(want) > 1e-6
        np.testing.assert_array_equal(inside[clear], want[clear] > 0)


def test_failed_containment_lp_is_a_solver_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """A flat set is decided by an LP per point; an LP without a solution is the project's
    SolverError (a CablecapError and a RuntimeError) naming the point, not a bare error."""
    import scipy.optimize

    from cablecap import CablecapError, SolverError

    class NoSolution:
        x = None
        message = "simulated failure"

    monkeypatch.setattr(scipy.optimize, "linprog", lambda *a, **k: NoSolution())
    flat = np.array([[1.0, 2.0], [0.0, 0.0]])  # both generators on the x axis: no interior
    with pytest.raises(SolverError, match="point 0: simulated failure") as err:
        contains(flat, np.zeros(2), np.ones(2), np.zeros(2), np.array([[0.5, 0.0]]))
    assert isinstance(err.value, CablecapError) and isinstance(err.value, RuntimeError)
