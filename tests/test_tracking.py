"""Closed-loop tracking (:mod:`cablecap.tracking`): exact-model runs follow the reference to
the integrator's tolerance, a known gain gives the textbook error dynamics, model errors
give a bounded nonzero error, the length PD's error scales with the noise, perturbed
robots are deterministic and within their bounds, and bad input is refused by name.

The reference for the exactness tests is the README's time-optimal motion slowed down by
a factor 2 (part of it; sd / 2, sdd / 4): the dynamic part of the wrench shrinks by 4 while gravity
stays, so the wanted wrench lies inside W with room for the feedback and no force
saturates. (The time-optimal motion itself rides W's facets: between grid points the
interpolation scheme leaves W by O(ds^2), so the forces saturate and the error is of that
order, not the integrator's; see ``test_robustness_compares_the_profiles``.)
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import cablecap
from cablecap import InputError, perturbed, robots, robustness, time_optimal, track
from cablecap.motion import conservative_motion, trajectory
from cablecap.timeopt import TimeOptimal
from cablecap.tracking import Gains

WAYPOINTS = np.deg2rad([[-150.0, 120.0], [0.0, 0.0], [150.0, -120.0]])
#: Part of its first half, for the exactness tests: the whole path passes near q = 0,
#: where cable 2 has no force to give and the feedback of a slowed motion saturates.
PART = np.deg2rad([[-150.0, 120.0], [-60.0, 50.0]])


def _slowed(best: TimeOptimal, c: float) -> TimeOptimal:
    """The same path traversed c times slower: sd / c, sdd / c^2, t * c."""
    return replace(
        best,
        sd=best.sd / c,
        sdd=best.sdd / c**2,
        t=best.t * c,
        qdot=best.qdot / c,
        qddot=best.qddot / c**2,
        duration=best.duration * c,
    )


@pytest.fixture(scope="module")
def planar():
    return robots.paper_planar()


@pytest.fixture(scope="module")
def best(planar):
    return time_optimal(planar, WAYPOINTS, 21)


@pytest.fixture(scope="module")
def slow(planar):
    return _slowed(time_optimal(planar, PART, 21), 2.0)


@pytest.fixture(scope="module")
def exact_runs(planar, slow):
    return {dt: track(planar, slow, dt=dt) for dt in (2e-2, 1e-2)}


def test_exact_model_follows_the_reference_to_the_integrators_tolerance(exact_runs) -> None:
    """With the exact model, no noise and forces within bounds the error equation is
    e'' + Kd e' + Kp e = 0 from e = 0: the only error is RK4's, fourth order in the step
    (halving dt divides it by ~16), and below 1e-5 rad at dt = 10 ms (measured 2.4e-6;
    without feedback, Kp = Kd = 0, the reference alone is integrated to 1e-13)."""
    coarse, fine = exact_runs[2e-2], exact_runs[1e-2]
    for ds in (coarse, fine):
        assert not ds.saturated.any()
        assert set(ds.q.dims) == {"time", "coordinate"}
        assert ds.error_norm.attrs["units"] == "rad"
        assert ds.forces.attrs["units"] == "N"
        assert ds.time.attrs["units"] == "s"
        assert np.all((ds.forces >= ds.f_min - 1e-9) & (ds.forces <= ds.f_max + 1e-9))
    assert fine.attrs["max_error"] < 1e-5
    ratio = coarse.attrs["max_error"] / fine.attrs["max_error"]
    assert 8.0 < ratio < 32.0, ratio
    # the reference is played at its grid times
    assert fine.time.values[-1] == pytest.approx(fine.attrs["duration_s"])


def test_a_known_gain_gives_the_textbook_error_dynamics(planar, slow) -> None:
    """Computed torque on the exact model: e'' + Kd e' + Kp e = 0 exactly (the feedback
    linearises the robot), so an initial offset e0 with e'(0) = 0 decays as the damped
    oscillator e0 exp(-zeta w t) (cos w_d t + zeta w / w_d sin w_d t)."""
    w, zeta = 10.0, 0.2
    gains = Gains(kp=w**2, kd=2 * zeta * w)
    e0 = np.array([1e-3, -2e-3])
    ds = track(planar, slow, gains=gains, dt=1e-2, q0=slow.q[0] + e0)
    assert not ds.saturated.any()
    t = ds.time.values[:, None]
    wd = w * np.sqrt(1 - zeta**2)
    expected = e0 * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta * w / wd * np.sin(wd * t))
    # to RK4's error at w h = 0.1 (2e-4 of e0, measured 3.8e-7 rad)
    assert np.max(np.abs(ds.error.values - expected)) < 1e-6
    assert np.max(np.abs(ds.error.values)) > 1e-4  # the offset is seen, not lost


def test_a_perturbed_plant_gives_a_bounded_nonzero_error(planar, slow, exact_runs) -> None:
    plant = perturbed(planar, mass=0.05, anchors=0.002, seed=3)
    ds = track(planar, slow, plant=plant, dt=1e-2)
    assert ds.attrs["plant"] == "paper-planar (perturbed)"
    # well above the exact run's integration error, well below the path's scale
    assert ds.attrs["max_error"] > 100 * exact_runs[1e-2].attrs["max_error"]
    assert 1e-4 < ds.attrs["max_error"] < 0.05
    # the pose estimate is biased by the anchor error: it differs from the plant's pose
    assert np.max(np.abs(ds.q_est.values - ds.q.values)) > 1e-5


def test_length_pd_error_scales_with_the_noise(planar, slow) -> None:
    """The exact model with feed-forward tensions and no noise follows the reference
    closely (7e-6 rad at 10 ms steps); the same noise sequence (same seed) ten times
    larger gives an about ten times larger error (the closed loop is nearly linear at
    these small errors; a few clipped forces keep it from being exactly so). The length
    loop is softened to 500 N/m so that 10 ms steps resolve it (the default 5 kN/m wants
    about 1 ms)."""
    gains = Gains(length_kp=500.0, length_kd=20.0)
    runs = {
        sigma: track(
            planar, slow, controller="length_pd", noise=sigma, gains=gains, dt=1e-2, seed=7
        )
        for sigma in (0.0, 1e-4, 1e-3)
    }
    assert runs[0.0].attrs["max_error"] < 2e-5
    small, large = runs[1e-4].attrs["max_error"], runs[1e-3].attrs["max_error"]
    assert small > 5 * runs[0.0].attrs["max_error"]
    assert 7.0 < large / small < 13.0, large / small
    assert runs[1e-3].attrs["controller"] == "length_pd"
    assert runs[1e-3].attrs["noise_m"] == 1e-3


def test_perturbed_is_deterministic_and_within_its_bounds(planar) -> None:
    a = perturbed(planar, mass=0.05, anchors=0.002, seed=11)
    assert a == perturbed(planar, mass=0.05, anchors=0.002, seed=11)
    assert a != perturbed(planar, mass=0.05, anchors=0.002, seed=12)
    for nominal, link in zip(planar.links, a.links, strict=True):
        k = link.mass / nominal.mass
        assert 0.95 <= k <= 1.05 and k != 1.0
        np.testing.assert_allclose(np.asarray(link.inertia), k * np.asarray(nominal.inertia))
    for nominal, cable in zip(planar.cables, a.cables, strict=True):
        base, moved = np.asarray(nominal.attachments[0].location), cable.attachments[0].location
        step = np.asarray(moved) - base
        assert np.linalg.norm(step) == pytest.approx(0.002, rel=1e-9)
        assert step[1] == 0.0  # the planar robot (XZ) stays in its plane
        assert cable.attachments[1] == nominal.attachments[1]
    same = perturbed(planar)
    assert same.links == planar.links and same.cables == planar.cables


def test_perturbed_centres_of_mass_change_the_dynamics_not_the_cables(planar) -> None:
    """Each link's centre of mass moves by exactly ``com`` in the robot's plane; attachment
    points given relative to it stay where they are on the link, so every cable length is
    the nominal one at every pose, while M changes. The mass and anchor errors of a seed
    are those drawn without ``com``."""
    a = perturbed(planar, mass=0.05, anchors=0.002, com=0.01, seed=5)
    b = perturbed(planar, mass=0.05, anchors=0.002, seed=5)
    assert [lk.mass for lk in a.links] == [lk.mass for lk in b.links]
    assert [c.attachments[0] for c in a.cables] == [c.attachments[0] for c in b.cables]
    assert any(att.reference == "com" for c in planar.cables for att in c.attachments)
    for nominal, link in zip(planar.links, a.links, strict=True):
        step = np.asarray(link.com) - np.asarray(nominal.com)
        assert np.linalg.norm(step) == pytest.approx(0.01, rel=1e-9)
        assert step[1] == 0.0
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, size=(5, planar.dof))
    np.testing.assert_allclose(
        cablecap.cable_lengths(a, q), cablecap.cable_lengths(b, q), rtol=0, atol=1e-12
    )
    assert np.abs(cablecap.dynamics(a, q).M - cablecap.dynamics(b, q).M).max() > 1e-4


def test_conservative_motion_plays_the_eq21_profile(planar, best) -> None:
    cons = conservative_motion(planar, best)
    np.testing.assert_allclose(cons.at(cons.t).q, best.q, atol=1e-12)
    ds = trajectory(planar, WAYPOINTS, n=21)
    np.testing.assert_allclose(cons.sd, ds.conservative_sd.values)
    assert cons.duration == pytest.approx(ds.attrs["conservative_duration_s"], rel=0.05)
    assert cons.duration > best.duration


def test_robustness_compares_the_profiles(planar, best) -> None:
    ds = robustness(planar, best, runs=2, mass=0.05, anchors=0.001, dt=2.5e-2)
    assert list(ds.profile.values) == ["time_optimal", "conservative"]
    assert ds.max_error.shape == (2, 2)
    assert np.all(ds.max_error > 0)
    assert np.all((ds.saturated_fraction >= 0) & (ds.saturated_fraction <= 1))
    # the time-optimal motion uses all of W: model errors push it out; the conservative
    # profile keeps room
    fractions = ds.saturated_fraction
    assert fractions.sel(profile="time_optimal") >= fractions.sel(profile="conservative")
    assert ds.worst_error.sel(profile="time_optimal") == ds.max_error[0].max()
    assert ds.duration.sel(profile="conservative") > ds.duration.sel(profile="time_optimal")


@pytest.mark.parametrize(
    ("call", "culprit"),
    [
        (lambda r, b: track(r, b, controller="pid"), "controller"),
        (lambda r, b: track(r, b.q), "trajectory"),
        (lambda r, b: track(r, b, noise=-1.0), "noise"),
        (lambda r, b: track(r, b, dt=0.0), "dt"),
        (lambda r, b: track(r, b, q0=[0.0]), "q0"),
        (lambda r, b: track(r, b, q0="home"), "q0"),
        (lambda r, b: track(r, b, gains="stiff"), "gains"),
        (lambda r, b: track(r, b, plant=robots.paper_spatial()), "plant"),
        (lambda r, b: Gains(kp=-1.0), "kp"),
        (lambda r, b: Gains(kd=float("nan")), "kd"),
        (lambda r, b: perturbed(r, mass=1.5), "mass"),
        (lambda r, b: perturbed(r, anchors=-0.1), "anchors"),
        (lambda r, b: robustness(r, b, runs=0), "runs"),
    ],
)
def test_bad_input_names_the_culprit(planar, best, call, culprit) -> None:
    with pytest.raises(InputError, match=culprit):
        call(planar, best)


def test_track_command_writes_the_dataset_and_figures(tmp_path) -> None:
    """``cablecap track``: 5 % mass error, anchors and noise; a NetCDF file with units and
    the two figures, and one summary line on standard output."""
    import xarray as xr
    from typer.testing import CliRunner

    from cablecap.cli import app

    out, figures = tmp_path / "track.nc", tmp_path / "figs"
    result = CliRunner().invoke(
        app,
        ["track", "paper-planar", "--waypoints", "-150,120;-60,50", "--deg", "--n", "11"]
        + ["--controller", "length_pd", "--mass-error", "5%", "--anchor-error", "0.002"]
        + ["--length-noise", "1e-4", "--dt", "0.02", "--quiet"]
        + ["--out", str(out), "--figures", str(figures)],
    )
    assert result.exit_code == 0, result.output
    assert "largest tracking error" in result.stdout
    assert len(result.stdout.strip().splitlines()) == 1
    ds = xr.open_dataset(out)
    assert ds.attrs["controller"] == "length_pd"
    assert ds.attrs["mass_error"] == 0.05
    assert ds.attrs["plant"] == "paper-planar (perturbed)"
    for name in ("q", "q_ref", "error", "error_norm", "forces", "saturated", "slack"):
        assert "units" in ds[name].attrs, name
    ds.close()
    for stem in ("tracking_error", "tracking_forces"):
        assert (figures / f"{stem}.png").stat().st_size > 0
        assert (figures / f"{stem}.pdf").stat().st_size > 0
