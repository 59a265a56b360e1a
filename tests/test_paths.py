"""Paths (cablecap.paths): resampling, profiles, the capability map of eq. (21) and task
scaling, against motions solved by hand.

Rest-to-rest along a straight path of length D with constant acceleration bound a and no
speed-dependent loss is bang-bang: accelerate to the midpoint and brake, T = 2 sqrt(D / a)
with peak speed sqrt(a D). With a speed cap v_c < sqrt(a D) the motion accelerates over
v_c^2 / (2 a), cruises, and brakes: T = D / v_c + v_c / a.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from cablecap import Attachment, Cable, InputError, Link, Robot, metrics
from cablecap.paths import capability_map, profile, resample, task_scaling
from cablecap.robots import paper_planar

PLANAR = paper_planar()


def slider(force: float) -> Robot:
    """A 1 kg point mass on a prismatic x joint between two cables anchored at x = -1 and
    x = +1, forces 0..force. Gravity along -z does no work along x: G = 0, M = 1, no
    Coriolis term, and L = (1, -1) (the left cable lengthens as x grows). Hence
    A_a = {f_2 - f_1} = [-force, force]: SEACM = force / 1 kg, kappa = 0."""
    cables = tuple(
        Cable(name, (Attachment(0, (x, 0.0, 0.0)), Attachment(1, (0.0, 0.0, 0.0))), 0.0, force)
        for name, x in (("left", -1.0), ("right", 1.0))
    )
    return Robot("slider", (Link("cart", "P_X", mass=1.0),), cables, gravity=(0.0, 0.0, -9.81))


# --------------------------------------------------------------------------------------
# Resampling
# --------------------------------------------------------------------------------------


def test_resample_is_by_arc_length() -> None:
    waypoints = np.array([[0.0, 0.0], [0.3, 0.4], [0.3, 1.4]])  # legs of 0.5 and 1.0
    s, q = resample(PLANAR, waypoints, n=31)
    assert s.shape == (31,) and q.shape == (31, 2)
    assert np.all(np.diff(s) > 0)
    np.testing.assert_allclose(np.diff(s), 0.05, rtol=1e-12)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.5, rel=1e-15)
    np.testing.assert_allclose(q[0], waypoints[0], atol=1e-15)
    np.testing.assert_allclose(q[-1], waypoints[-1], atol=1e-15)
    np.testing.assert_allclose(q[10], waypoints[1], atol=1e-12)  # s = 0.5: the corner
    # Consecutive samples are equally far apart in joint space (straight legs).
    np.testing.assert_allclose(np.linalg.norm(np.diff(q, axis=0), axis=1), 0.05, rtol=1e-9)


def test_resample_takes_the_short_way_across_the_seam() -> None:
    a, b = math.radians(170), math.radians(-170)
    s, q = resample(PLANAR, [[a, 0.5], [b, 0.5]], n=21)
    assert s[-1] == pytest.approx(math.radians(20), rel=1e-12)
    # Through +-180 deg, one degree per sample, folded into [-pi, pi).
    deg = np.rad2deg(np.unwrap(q[:, 0]))
    np.testing.assert_allclose(deg, 170 + np.arange(21), atol=1e-9)
    assert np.all((q[:, 0] >= -math.pi) & (q[:, 0] < math.pi))
    np.testing.assert_allclose(q[:, 1], 0.5)


def test_resample_bad_input() -> None:
    with pytest.raises(InputError, match="shape"):
        resample(PLANAR, [[0.0, 0.0]])
    with pytest.raises(InputError, match="shape"):
        resample(PLANAR, [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    with pytest.raises(InputError, match="not finite"):
        resample(PLANAR, [[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(InputError, match="zero length"):
        resample(PLANAR, [[0.5, 0.5], [0.5, 0.5]])
    with pytest.raises(InputError, match="2 samples"):
        resample(PLANAR, [[0.0, 0.0], [1.0, 1.0]], n=1)


# --------------------------------------------------------------------------------------
# Task scaling against hand solutions
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [101, 1001])
def test_bang_bang_rest_to_rest(n: int) -> None:
    """n odd: the switch at the midpoint falls on a sample and the piecewise-constant
    acceleration is integrated exactly."""
    length, a = 0.8, 40.0
    s = np.linspace(0.0, length, n)
    ts = task_scaling(s, np.full(n, a), np.zeros(n))
    assert ts.duration == pytest.approx(2 * math.sqrt(length / a), rel=1e-12)
    assert ts.speed[n // 2] == pytest.approx(math.sqrt(a * length), rel=1e-12)
    assert ts.speed.max() == ts.speed[n // 2]
    assert ts.speed[0] == 0.0 and ts.speed[-1] == 0.0
    # v(s) = sqrt(2 a s) up to the midpoint, mirrored after it.
    np.testing.assert_allclose(ts.speed, np.sqrt(2 * a * np.minimum(s, length - s)), atol=1e-9)
    # t(s) of constant acceleration from rest: sqrt(2 s / a) up to the midpoint.
    half = s <= length / 2
    np.testing.assert_allclose(ts.time[half], np.sqrt(2 * s[half] / a), rtol=1e-12, atol=1e-15)
    assert np.all(np.diff(ts.time) > 0)


@pytest.mark.parametrize("n", [100, 1000])
def test_bang_bang_with_even_samples_converges(n: int) -> None:
    """n even: the switch falls between samples; the error shrinks with the spacing."""
    length, a = 0.8, 40.0
    ds = length / (n - 1)
    ts = task_scaling(np.linspace(0.0, length, n), np.full(n, a), np.zeros(n))
    exact = 2 * math.sqrt(length / a)
    assert exact <= ts.duration <= exact * (1 + ds / length)


@pytest.mark.parametrize("n", [101, 1001])
def test_speed_cap_gives_trapezoid(n: int) -> None:
    """D = 1, a = 2, v_c = 1 < sqrt(a D): accelerating to v_c takes v_c^2 / (2 a) = 0.25,
    a multiple of the spacing for both n."""
    length, a, cap = 1.0, 2.0, 1.0
    s = np.linspace(0.0, length, n)
    ts = task_scaling(s, np.full(n, a), np.zeros(n), mcs=np.full(n, cap))
    assert ts.duration == pytest.approx(length / cap + cap / a, rel=1e-9)
    assert ts.speed.max() == pytest.approx(cap, rel=1e-12)
    np.testing.assert_allclose(ts.limit, cap)
    cruise = (s >= 0.25 - 1e-12) & (s <= 0.75 + 1e-12)
    np.testing.assert_allclose(ts.speed[cruise], cap, rtol=1e-9)


def test_start_and_end_speeds() -> None:
    """Flying start and finish at v0: accelerate to the midpoint, v_peak^2 = v0^2 + a D,
    and brake back to v0: T = 2 (v_peak - v0) / a."""
    length, a, n = 2.0, 3.0, 201
    v0 = math.sqrt(a * length)
    ts = task_scaling(np.linspace(0, length, n), np.full(n, a), np.zeros(n), v_start=v0, v_end=v0)
    v_peak = math.sqrt(v0**2 + a * length)
    assert ts.speed[0] == pytest.approx(v0) and ts.speed[-1] == pytest.approx(v0)
    assert ts.speed.max() == pytest.approx(v_peak, rel=1e-12)
    assert ts.duration == pytest.approx(2 * (v_peak - v0) / a, rel=1e-12)


def test_coriolis_limit_caps_the_speed() -> None:
    """Constant SEACM a and kappa k > 0: |accel| <= a - k v^2, so the speed stays below
    sqrt(a / k) (eq. 14), approached but never passed on a long path."""
    n, a, k = 401, 5.0, 0.8
    s = np.linspace(0.0, 50.0, n)
    ts = task_scaling(s, np.full(n, a), np.full(n, k))
    bound = math.sqrt(a / k)
    np.testing.assert_allclose(ts.limit, bound, rtol=1e-15)
    assert np.all(ts.speed <= bound * (1 + 1e-12))
    assert ts.speed.max() > 0.99 * bound
    # Curvature adds to kappa: the limit is sqrt(a / (k + c)).
    curved = task_scaling(s, np.full(n, a), np.full(n, k), curvature=np.full(n, 0.45))
    assert np.all(curved.speed <= math.sqrt(a / 1.25) * (1 + 1e-12))
    assert curved.duration > ts.duration


@pytest.mark.parametrize("bad", [np.nan, -1.0, 0.0])
def test_no_capability_no_motion(bad: float) -> None:
    """A pose with SEACM <= 0 (or NaN: not evaluable) where kappa > 0: the speed limit
    sqrt(max(SEACM, 0) / kappa) is 0 there, so a rest-to-rest traversal is impossible."""
    n = 51
    seacm = np.full(n, 3.0)
    seacm[20] = bad
    ts = task_scaling(np.linspace(0, 1, n), seacm, np.full(n, 0.1))
    assert ts.limit[20] == 0.0 and ts.speed[20] == 0.0
    assert math.isinf(ts.duration)


@pytest.mark.parametrize("bad", [np.nan, -1.0])
def test_no_capability_no_motion_without_coriolis(bad: float) -> None:
    n = 51
    seacm = np.full(n, 3.0)
    seacm[20] = bad
    ts = task_scaling(np.linspace(0, 1, n), seacm, np.zeros(n))
    assert ts.speed[20] == 0.0
    assert math.isinf(ts.duration)


def test_task_scaling_bad_input() -> None:
    s = np.linspace(0, 1, 5)
    ones = np.ones(5)
    with pytest.raises(InputError, match="increasing"):
        task_scaling(s[::-1], ones, ones)
    with pytest.raises(InputError, match="increasing"):
        task_scaling([0.0, 0.5, 0.5, 1.0], ones[:4], ones[:4])
    with pytest.raises(InputError, match="increasing"):
        task_scaling([0.0], [1.0], [1.0])
    with pytest.raises(InputError, match=r"seacm must have shape \(5,\)"):
        task_scaling(s, ones[:4], ones)
    with pytest.raises(InputError, match="kappa"):
        task_scaling(s, ones, np.ones((5, 1)))
    with pytest.raises(InputError, match="curvature"):
        task_scaling(s, ones, ones, curvature=ones[:3])
    with pytest.raises(InputError, match="mcs"):
        task_scaling(s, ones, ones, mcs=2.0)


def test_unlimited_speed_is_infinite_without_warnings() -> None:
    n = 11
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ts = task_scaling(np.linspace(0, 1, n), np.full(n, 2.0), np.zeros(n))
    assert np.all(np.isinf(ts.limit))


# --------------------------------------------------------------------------------------
# A real 1-DoF robot, and the capability map
# --------------------------------------------------------------------------------------


def test_slider_metrics_by_hand() -> None:
    force = 40.0
    robot = slider(force)
    assert robot.coordinates == ("x",) and robot.periodic == (False,)
    x = np.linspace(-0.5, 0.5, 7)[:, None]
    np.testing.assert_allclose(metrics.seacm(robot, x), force / 1.0, rtol=1e-12)
    np.testing.assert_array_equal(metrics.kappa(robot, x), 0.0)


@pytest.mark.parametrize("n", [33, 63])
def test_slider_task_scaling_is_bang_bang(n: int) -> None:
    """Along x from -0.4 to 0.4 (D = 0.8, a = 40 m/s^2): T = 2 sqrt(D / a) = 0.2828 s."""
    force, length = 40.0, 0.8
    robot = slider(force)
    prof = profile(robot, [[-0.4], [0.4]], n=n)
    assert prof.sizes == {"s": n, "coordinate": 1}
    np.testing.assert_allclose(prof.seacm.values, force, rtol=1e-12)
    np.testing.assert_array_equal(prof.kappa.values, 0.0)
    np.testing.assert_allclose(prof.curvature.values, 0.0, atol=1e-9)  # a straight path
    np.testing.assert_allclose(prof.u.values, np.linspace(0, 1, n), atol=1e-15)
    ts = task_scaling(prof.s.values, prof.seacm.values, prof.kappa.values, prof.curvature.values)
    assert ts.duration == pytest.approx(2 * math.sqrt(length / force), rel=1e-9)
    assert ts.speed.max() == pytest.approx(math.sqrt(force * length), rel=1e-9)


def test_capability_map_is_seacm_minus_kappa_v2() -> None:
    waypoints = np.deg2rad([[-150.0, 120.0], [0.0, 0.0], [150.0, -120.0]])
    prof = profile(PLANAR, waypoints, n=8)
    speeds = np.linspace(0.0, 8.0, 17)
    rho = capability_map(prof, speeds)
    assert rho.dims == ("s", "speed") and rho.shape == (8, 17)
    for i in range(8):
        for j, v in enumerate(speeds):
            # eq. (21): rho_hat = SEACM - kappa v^2.
            want = prof.seacm.values[i] - prof.kappa.values[i] * v**2
            assert rho.values[i, j] == pytest.approx(want, rel=1e-15, abs=1e-12)
    np.testing.assert_array_equal(rho.speed.values, speeds)
    np.testing.assert_array_equal(rho.u.values, prof.u.values)
    # The profile's SEACM is the metric at the resampled poses.
    np.testing.assert_allclose(prof.seacm.values, metrics.seacm(PLANAR, prof.q.values), rtol=1e-12)
    for bad in ([-1.0, 2.0], [[1.0]], [np.inf]):
        with pytest.raises(InputError, match="speeds"):
            capability_map(prof, bad)
