"""``cablecap trajectory``: the time-optimal motion along a path as a NetCDF Dataset, its
figures, and its bad inputs (exit code 2, one line).

One command run on the paper's Path 1 (planar robot, 301 points, the size
``tests/test_time_optimal.py`` compiles too) serves most tests; its numbers are checked
against the library's own calls made here (``time_optimal``, ``paths.profile`` +
``task_scaling``) and against eq. (1) through ``cablecap.dynamics``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import cablecap
from cablecap import plot
from cablecap.cli import app
from cablecap.metrics import evaluate
from cablecap.paths import profile, task_scaling
from cablecap.report import PATHS_DEG

runner = CliRunner()

#: The grid of tests/test_time_optimal.py: its compiled kernels serve this module too.
N = 301
PATH_1 = ";".join(",".join(f"{v:g}" for v in q) for q in PATHS_DEG["Path 1"])
VARIABLES = (
    "t",
    "q",
    "qdot",
    "qddot",
    "sd",
    "sdd",
    "sd_max",
    "speed",
    "forces",
    "residual",
    "f_min",
    "f_max",
    "conservative_sd",
    "conservative_speed",
    "conservative_t",
)


def invoke(*args: str):
    return runner.invoke(app, ["--no-cache", *args])


def assert_usage_error(result, *culprits: str) -> None:
    """Exit code 2 and exactly one line on standard error, naming the culprit(s)."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for c in culprits:
        assert c in lines[0], (c, lines[0])


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[xr.Dataset, Path]:
    """Path 1 of the paper through ``cablecap trajectory``, with its figures."""
    folder = tmp_path_factory.mktemp("trajectory")
    out, figures = folder / "traj.nc", folder / "figures"
    result = invoke(
        "trajectory",
        "paper-planar",
        "--waypoints",
        PATH_1,
        "--deg",
        "--n",
        str(N),
        "--out",
        str(out),
        "--figures",
        str(figures),
    )
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as ds:
        return ds.load(), figures


@pytest.fixture(scope="module")
def robot() -> cablecap.Robot:
    return cablecap.robots.paper_planar()


def test_dataset_has_the_motion_both_profiles_and_attributes(run) -> None:
    ds, _ = run
    assert set(VARIABLES) <= set(ds.data_vars)
    assert dict(ds.sizes) == {"s": N, "coordinate": 2, "cable": 4}
    assert ds.q.dims == ("s", "coordinate") and ds.forces.dims == ("s", "cable")
    assert list(ds.coordinate.values) == ["q1", "q2"]
    assert ds.attrs["robot"] == "paper-planar" and ds.attrs["tension_method"] == "min_norm"
    assert ds.t.attrs["units"] == "s" and ds.forces.attrs["units"] == "N"
    assert ds.qdot.attrs["units"] == "rad/s" and ds.s.attrs["units"] == "rad"
    assert ds.attrs["duration_s"] == ds.t.values[-1]
    assert ds.attrs["conservative_duration_s"] == ds.conservative_t.values[-1]


def test_exact_profile_is_time_optimals(run, robot) -> None:
    ds, _ = run
    best = cablecap.time_optimal(robot, np.deg2rad(PATHS_DEG["Path 1"]), N, with_forces=False)
    np.testing.assert_allclose(ds.attrs["duration_s"], best.duration, rtol=1e-12)
    for name in ("s", "t", "sd", "sdd", "sd_max", "q", "qdot", "qddot"):
        np.testing.assert_allclose(ds[name].values, getattr(best, name), rtol=1e-12, err_msg=name)


def test_conservative_profile_is_task_scaling_on_the_same_path(run, robot) -> None:
    """Path 1's waypoints are collinear: the command's spline is the polyline that
    ``paths.profile`` resamples (curvature there by finite differences, ~1e-12)."""
    ds, _ = run
    p = profile(robot, np.deg2rad(PATHS_DEG["Path 1"]), n=N)
    want = task_scaling(p.s.values, p.seacm.values, p.kappa.values, p.curvature.values)
    np.testing.assert_allclose(ds.attrs["conservative_duration_s"], want.duration, rtol=1e-9)
    np.testing.assert_allclose(ds.conservative_speed.values, want.speed, rtol=1e-9, atol=1e-9)
    # The exact profile uses all of W, the conservative one a ball inside it.
    assert ds.attrs["duration_s"] <= ds.attrs["conservative_duration_s"]
    assert np.all(ds.sd.values <= ds.sd_max.values * (1 + 1e-12))


def test_forces_within_bounds_realise_the_motion(run, robot) -> None:
    ds, _ = run
    f = ds.forces.values
    # The paper's planar robot: 0 <= f <= 250 N on every cable (docs/reproduction.md).
    np.testing.assert_array_equal(ds.f_min.values, np.broadcast_to(robot.f_min, f.shape))
    np.testing.assert_array_equal(ds.f_max.values, np.broadcast_to(robot.f_max, f.shape))
    assert np.all(f >= robot.f_min) and np.all(f <= robot.f_max)
    # Eq. (1): -L^T f = M qdd + C(q, qdot) + G, evaluated here from the stored motion.
    dyn = cablecap.dynamics(robot, ds.q.values)
    need = np.einsum("nij,nj->ni", dyn.M, ds.qddot.values) + dyn.coriolis(ds.qdot.values) + dyn.G
    made = -np.einsum("nji,nj->ni", dyn.L, f)
    scale = np.linalg.norm(need, axis=1).max()
    np.testing.assert_allclose(made, need, atol=1e-9 * scale)


def test_figures_are_written(run) -> None:
    _, figures = run
    for name in ("phase_plane", "tensions"):
        for suffix in (".png", ".pdf"):
            assert (figures / f"{name}{suffix}").stat().st_size > 0, name


def test_path_file_and_another_tension_method(tmp_path: Path, robot) -> None:
    """Path 2 (across the +-180 deg seams) from a CSV file, forces by the LP of min_sum."""
    csv = tmp_path / "path2.csv"
    csv.write_text("# q1, q2 in degrees\n" + "\n".join(f"{a},{b}" for a, b in PATHS_DEG["Path 2"]))
    out = tmp_path / "p2.nc"
    result = invoke(
        "trajectory",
        "paper-planar",
        "--path",
        str(csv),
        "--deg",
        "--method",
        "min_sum",
        "--out",
        str(out),
    )
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as ds:
        best = cablecap.time_optimal(robot, np.deg2rad(PATHS_DEG["Path 2"]), N, with_forces=False)
        np.testing.assert_allclose(ds.attrs["duration_s"], best.duration, rtol=1e-12)
        assert ds.attrs["tension_method"] == "min_sum"
        want = cablecap.tensions(robot, best.q, best.qdot, best.qddot, method="min_sum")
        np.testing.assert_allclose(ds.forces.values, want.forces, rtol=1e-12, atol=1e-9)
        npy = tmp_path / "path2.npy"
        np.save(npy, np.deg2rad(PATHS_DEG["Path 2"]))
        again = tmp_path / "p2b.nc"
        result = invoke("trajectory", "paper-planar", "--path", str(npy), "--out", str(again))
        assert result.exit_code == 0, result.output
        with xr.open_dataset(again) as other:
            np.testing.assert_allclose(other.t.values, ds.t.values, rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "culprits"),
    [
        (["--waypoints", "0,0;1,x"], ["--waypoints", "waypoint 2", "'1,x'"]),
        (["--waypoints", "0,0;1,2,3"], ["--waypoints", "waypoint 2", "needs 2"]),
        (["--waypoints", "0,0"], ["--waypoints", "at least 2"]),
        ([], ["--waypoints", "--path"]),
        (["--waypoints", "0,0;1,1", "--method", "fastest"], ["--method", "'fastest'"]),
        (["--waypoints", "0,0;1,1", "--n", "1"], ["--n"]),
        (["--waypoints", "0,0;0,0"], ["waypoints 0 and 1 coincide"]),
        # Out and back: q' = 0 at the turn, half way (sqrt(0.5) of 2 sqrt(0.5)).
        (["--waypoints", "0,0;0.5,0.5;0,0", "--n", "301"], ["turns back", "s = 0.707107"]),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, args: list[str], culprits) -> None:
    out = tmp_path / "x.nc"
    assert_usage_error(invoke("trajectory", "paper-planar", *args, "--out", str(out)), *culprits)
    assert not out.exists()


def test_bad_files_and_output_name(tmp_path: Path) -> None:
    out = str(tmp_path / "x.nc")
    text = tmp_path / "bad.csv"
    text.write_text("0, 0\n1, one\n")
    assert_usage_error(
        invoke("trajectory", "paper-planar", "--path", str(text), "--out", out), "bad.csv"
    )
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros(4))
    assert_usage_error(
        invoke("trajectory", "paper-planar", "--path", str(flat), "--out", out), "flat.npy"
    )
    missing = str(tmp_path / "missing.csv")
    assert_usage_error(
        invoke("trajectory", "paper-planar", "--path", missing, "--out", out), "missing.csv"
    )
    bad_out = str(tmp_path / "x.zarr")
    assert_usage_error(
        invoke("trajectory", "paper-planar", "--waypoints", PATH_1, "--out", bad_out), "--out"
    )


def test_path_through_a_pose_the_cables_cannot_hold(tmp_path: Path, robot) -> None:
    """From (40, -140) deg the robot cannot start at rest: W does not hold the pose's
    gravity wrench there (its SEACM is negative: computed here at the 301-pose batch size
    that the module's kernels are compiled for)."""
    start = np.deg2rad([40.0, -140.0])
    seacm = evaluate(robot, np.broadcast_to(start, (N, 2)), ("seacm", "kappa"))["seacm"]
    assert seacm[0] < 0
    out = tmp_path / "x.nc"
    result = invoke(
        "trajectory", "paper-planar", "--waypoints", "40,-140;50,-130", "--deg", "--out", str(out)
    )
    # Found by the computation, after the progress of its first stage: the error is the
    # last line.
    assert result.exit_code == 2, result.output
    *progress, last = result.stderr.strip().splitlines()
    assert progress == ["paper-planar: trajectory: time-optimal profile"], result.stderr
    assert last.startswith("cablecap: error: ") and "sd_start" in last, last
    assert not out.exists()


# --------------------------------------------------------------------------- the figures' helpers


def _gids(ax) -> list[str]:
    return [str(a.get_gid()) for a in [*ax.lines, *ax.collections] if a.get_gid()]


def test_phase_plane_draws_limit_profiles_and_infeasible_region() -> None:
    s = np.linspace(0.0, 2.0, 21)
    sd = np.sin(np.pi * s / 2.0)
    limit = np.where(s < 1.5, 1.0 + s, np.inf)  # no facet bounds the speed at the end
    fig, ax = plt.subplots()
    got = plot.phase_plane(s, sd, limit, conservative=sd / 2, ax=ax, title="P")
    assert got is ax
    assert {"limit", "exact", "conservative", "infeasible"} <= set(_gids(ax))
    (drawn,) = [ln for ln in ax.lines if ln.get_gid() == "limit"]
    assert np.all(np.isnan(np.asarray(drawn.get_ydata())[s >= 1.5]))  # inf is not drawn
    assert ax.get_xlim() == (0.0, 2.0) and ax.get_ylim()[1] >= 1.25 * sd.max()
    assert len(ax.get_legend().get_texts()) == 4
    plt.close(fig)
    with pytest.raises(cablecap.InputError, match="sd_max"):
        plot.phase_plane(s, sd, limit[:-1])


def test_tension_profiles_shared_and_pose_dependent_bounds() -> None:
    t = np.linspace(0.0, 1.0, 11)
    forces = np.stack([t, 1 - t, 0.5 + 0 * t], axis=1)
    fig, ax = plt.subplots()
    plot.tension_profiles(t, forces, 0.0, 2.0, ax=ax, cables=["a", "b", "c"])
    assert _gids(ax) == ["force:a", "force:b", "force:c", "f_min", "f_max"]
    plt.close(fig)
    # Pose-dependent bounds, different per cable: each cable's own pair.
    lo = np.stack([0.1 * t, 0 * t, 0 * t], axis=1)
    ax = plot.tension_profiles(t, forces, lo, 2.0)
    assert sum(g.startswith("f_min:") for g in _gids(ax)) == 3
    assert sum(g == "f_max" for g in _gids(ax)) == 1
    with pytest.raises(cablecap.InputError, match="cables"):
        plot.tension_profiles(t, forces, 0.0, 2.0, cables=["a"])
    with pytest.raises(cablecap.InputError, match="broadcast"):
        plot.tension_profiles(t, forces, np.zeros(2), 2.0)
    plt.close("all")


def test_overlay_profile_joins_the_capability_maps_legend() -> None:
    s = np.linspace(0.0, 1.0, 11)
    v = np.linspace(0.0, 4.0, 9)
    rho = 10.0 - v[None, :] ** 2 + 0 * s[:, None]  # eq. (21) with SEACM 10, kappa 1
    ax = plot.capability_map(s, v, rho, profile=(s, 1 + 0 * s))
    before = [t.get_text() for t in ax.get_legend().get_texts()]
    assert plot.overlay_profile(ax, s, 3 + 0 * s, label="exact") is ax
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [*before, "exact"]
    assert "overlay" in _gids(ax)
    plt.close("all")


def test_library_function_gives_the_dataset_the_command_writes(run, robot) -> None:
    """``cablecap.trajectory`` is the command's Dataset, without the file."""
    ds, _ = run
    got = cablecap.trajectory(robot, np.deg2rad(PATHS_DEG["Path 1"]), n=N)
    assert set(got.data_vars) == set(ds.data_vars) and got.attrs == ds.attrs
    for name in ds.variables:
        np.testing.assert_array_equal(got[name].values, ds[name].values, err_msg=name)
        assert got[name].attrs == ds[name].attrs, name
    with pytest.raises(cablecap.InputError, match="method"):
        cablecap.trajectory(robot, np.deg2rad(PATHS_DEG["Path 1"]), method="fastest")
