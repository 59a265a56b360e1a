"""The command line (cablecap.cli) through typer's CliRunner, plus one real process for
the exit code and standard error of bad input.

The workspace grid here (both joints -180:180:30 deg) is the grid of
``test_mcs.coarse_planar_grid``, so its compiled kernels are shared and its values are
compared with the library's.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import cablecap
import strict_json
from cablecap import Attachment, Cable, Link, Robot, save
from cablecap.cli import app
from cablecap.metrics import METRICS
from cablecap.report import PATHS_DEG
from cablecap.robots import paper_planar, paper_spatial
from cablecap.timeopt import time_optimal
from test_mcs import coarse_planar_grid

runner = CliRunner()

AXES = ["--axis", "q1=-180:180:30", "--axis", "q2=-180:180:30", "--deg"]


def invoke(*args: str):
    return runner.invoke(app, list(args))


def assert_usage_error(result, *culprits: str) -> None:
    """Exit code 2 and exactly one line on standard error, naming the culprit(s)."""
    assert result.exit_code == 2, (result.exit_code, result.output)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for c in culprits:
        assert c in lines[0], (c, lines[0])


def test_robots_lists_the_built_ins() -> None:
    result = invoke("robots")
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert any(ln.startswith("paper-planar") and "d=2 m=4" in ln for ln in lines), lines
    assert any(ln.startswith("paper-spatial") and "d=6 m=7" in ln for ln in lines), lines


def test_pose_json_gives_the_published_seacm() -> None:
    result = invoke("pose", "paper-planar", "--q", "0,150", "--deg", "--json")
    assert result.exit_code == 0, result.output
    out = strict_json.loads(result.stdout)
    # Published: SEACM 141.91 rad/s^2 at q2 = (0, 150) deg (Section 5.2, Fig. 7b).
    assert round(out["seacm"], 2) == 141.91
    assert out["robot"] == "paper-planar"
    assert out["q"] == {"q1": 0.0, "q2": pytest.approx(math.radians(150))}
    assert set(METRICS) <= set(out)
    assert out["sw"] is True and out["pcw"] is True  # SEACM > 0
    assert out["speed_bound"] == pytest.approx(math.sqrt(out["seacm"] / out["kappa"]))


def test_pose_text_output() -> None:
    result = invoke("pose", "paper-planar", "--q", "0,150", "--deg")
    assert result.exit_code == 0, result.output
    assert re.search(r"seacm\s+141\.9", result.stdout)
    assert "method: exact (facets)" in result.stdout  # C(4, 1) facet subsets: enumerated


def test_pose_bad_input() -> None:
    assert_usage_error(invoke("pose", "paper-planar", "--q", "1,2,3"), "--q", "needs 2 values")
    assert_usage_error(invoke("pose", "paper-planar", "--q", "1,abc"), "--q", "'1,abc'")
    assert_usage_error(invoke("pose", "no-such-robot", "--q", "1,2"), "'no-such-robot'")


def test_workspace_netcdf(tmp_path: Path) -> None:
    out = tmp_path / "ws.nc"
    result = invoke(
        "workspace", "paper-planar", *AXES, "--metrics", "seacm,sw,mcs", "--out", str(out)
    )
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.stderr
    with xr.open_dataset(out) as f:
        ds = f.load()
    assert {"seacm", "sw", "mcs", "valid"} <= set(ds.data_vars)
    assert ds.seacm.dims == ("q1", "q2") and ds.seacm.shape == (12, 12)
    want = coarse_planar_grid()
    np.testing.assert_array_equal(ds.q1.values, want.q1.values)
    for name in ("seacm", "sw", "mcs", "valid"):
        xr.testing.assert_identical(ds[name], want[name])


def test_workspace_zarr(tmp_path: Path) -> None:
    out = tmp_path / "ws.zarr"
    args = ("--metrics", "seacm,kappa,wcw", "--quiet", "--out", str(out))
    result = invoke("workspace", "paper-planar", *AXES, *args)
    assert result.exit_code == 0, result.output
    assert result.stderr == ""  # --quiet
    ds = xr.open_zarr(out, consolidated=False).load()
    assert {"seacm", "kappa", "wcw", "valid"} <= set(ds.data_vars)
    assert ds.wcw.dtype == bool
    for name in ("seacm", "kappa", "wcw"):
        xr.testing.assert_identical(ds[name], coarse_planar_grid()[name])


def test_workspace_fixed_coordinate(tmp_path: Path) -> None:
    """A 2-degree line in q1 at q2 = 150 deg: 180 poses, run padded to 256 like the grids
    above (one compiled kernel for all of them)."""
    out = tmp_path / "slice.nc"
    fix = ("--fix", "q2=150", "--deg", "--metrics", "seacm", "--quiet")
    result = invoke("workspace", "paper-planar", "--axis", "q1=-180:180:2", *fix, "--out", str(out))
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as ds:
        assert ds.seacm.dims == ("q1",) and ds.seacm.shape == (180,)
        assert float(ds.q2) == pytest.approx(math.radians(150))
        assert float(ds.q1[90]) == pytest.approx(0.0, abs=1e-12)
        # Published: SEACM 141.91 rad/s^2 at q2 = (0, 150) deg (Section 5.2).
        assert round(float(ds.seacm[90]), 2) == 141.91


@pytest.mark.parametrize(
    ("change", "culprits"),
    [
        ({"axis1": "q1=0:1"}, ["--axis", "'q1=0:1'"]),
        ({"axis1": "q1"}, ["--axis", "'q1'"]),
        ({"axis1": "q1=0:x:1"}, ["--axis q1", "'x'"]),
        ({"axis1": "q1=-180:180:0"}, ["q1", "step must be positive"]),
        ({"axis1": "q3=0:10:5"}, ["'q3'"]),
        ({"metrics": "seacm,foo"}, ["'foo'"]),
        ({"out": "ws.csv"}, ["--out", "ws.csv", ".nc or .zarr"]),
    ],
)
def test_workspace_bad_input(tmp_path: Path, change: dict, culprits: list[str]) -> None:
    spec = {"axis1": "q1=-180:180:30", "metrics": "seacm", "out": "ws.nc"} | change
    args = ["workspace", "paper-planar", "--axis", spec["axis1"], "--axis", "q2=-180:180:30"]
    args += ["--deg", "--metrics", spec["metrics"], "--out", str(tmp_path / spec["out"])]
    assert_usage_error(invoke(*args), *culprits)
    assert not (tmp_path / spec["out"]).exists()


def test_convert_then_pose_gives_the_same_seacm(tmp_path: Path) -> None:
    target = tmp_path / "planar.toml"
    result = invoke("convert", "paper-planar", str(target))
    assert result.exit_code == 0, result.output
    assert target.is_file()
    pose = ("--q", "0,150", "--deg", "--json")
    built_in = strict_json.loads(invoke("pose", "paper-planar", *pose).stdout)
    from_file = invoke("pose", str(target), *pose)
    assert from_file.exit_code == 0, from_file.output
    assert strict_json.loads(from_file.stdout)["seacm"] == pytest.approx(
        built_in["seacm"], rel=1e-12
    )


def test_console_script_bad_input_exit_code() -> None:
    """A real process: exit code 2, one line on standard error, no traceback."""
    script = shutil.which("cablecap", path=str(Path(sys.executable).parent))
    if script is None:
        pytest.skip("the cablecap console script is not installed next to this Python")
    proc = subprocess.run(
        [script, "pose", "paper-planar", "--q", "1,2,3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("cablecap: error:") and "needs 2 values" in lines[0]


SUMMARY_KEYS = (
    "sw_fraction",
    "sw_components",
    "wcw_fraction",
    "wcw_components",
    "pcw_fraction",
    "seacm_q1",
    "seacm_q2",
    "seacm_max",
    "seacm_argmax_deg",
    "mcs_max",
    "mcs_argmax_deg",
    "mcs_max_ball",
    "braking_mcs_max",
    "braking_mcs_ratio_median",
    "spatial_sw_fraction",
    "spatial_wcw_fraction",
    "spatial_ifw_wcw_fraction",
    "spatial_ifw_wcw_components",
    "path_1_time_s",
    "path_2_time_s",
    "path_1_time_optimal_s",
    "path_2_time_optimal_s",
)


@pytest.mark.timeout(300)
def test_paper_end_to_end(tmp_path: Path) -> None:
    """Both case studies with a coarse spatial grid (~10-30 s, most of it the planar
    study's 1-degree grid and its MCS filters). The job runs side jobs and the figures in
    two background threads: a deadlock there fails on the timeout."""
    out = tmp_path / "paper"
    result = invoke("paper", "--out", str(out), "--spatial-step", "0.1")
    assert result.exit_code == 0, result.output
    summary = strict_json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(summary)
    for key in ("sw_fraction", "wcw_fraction", "pcw_fraction"):
        assert 0.0 <= summary[key] <= 1.0, key
    for key in ("spatial_sw_fraction", "spatial_wcw_fraction"):
        assert 0.0 <= summary[key] <= 1.0, key
    # Published (Section 5.2; docs/reproduction.md): SW 87.1 % in 1 region, WCW 67.4 % in 2,
    # SEACM(0, 150 deg) 141.91, max SEACM 187.42, max MCS 7.69.
    assert round(100 * summary["sw_fraction"], 1) == 87.1 and summary["sw_components"] == 1
    assert round(100 * summary["wcw_fraction"], 1) == 67.4 and summary["wcw_components"] == 2
    assert round(summary["seacm_q2"], 2) == 141.91
    assert round(summary["seacm_max"], 2) == 187.42
    assert round(summary["mcs_max"], 2) == 7.69
    # Fig. 10c: a certified braking speed somewhere, none outside the static workspace.
    assert summary["braking_mcs_max"] > 0 and summary["braking_mcs_ratio_median"] > 0
    with (
        xr.open_dataset(out / "planar_braking.nc") as braking,
        xr.open_dataset(out / "planar.nc") as planar,
    ):
        outside = ~planar.sw.sel(q1=braking.q1, q2=braking.q2, method="nearest").values
        assert np.all(braking.braking_mcs.values[outside] == 0)
    assert "Certified braking MCS" in (out / "report.md").read_text()
    # Published qualitatively (Section 5.3): the spatial SW is larger than its WCW.
    assert summary["spatial_sw_fraction"] > summary["spatial_wcw_fraction"]
    # Not in the paper: the WCW where no two cables cross, against cablecap.clearance.
    with xr.open_dataset(out / "spatial.nc") as spatial:
        free = spatial.wcw & spatial.ifw
        assert summary["spatial_ifw_wcw_fraction"] == pytest.approx(float(free.mean()))
        assert summary["spatial_ifw_wcw_fraction"] <= summary["spatial_wcw_fraction"]
        q = np.stack(np.meshgrid(spatial.x, spatial.y, spatial.z, indexing="ij"), axis=-1).reshape(
            -1, 3
        )[::97]
        poses = np.concatenate([q, np.zeros_like(q)], axis=-1)
        ifw = spatial.ifw.values.reshape(-1)[::97]
        np.testing.assert_array_equal(ifw, cablecap.clearance(paper_spatial(), poses) >= 0)
    assert "interference-free" in (out / "report.md").read_text()
    # The exact profile uses all of W; the task scaling a ball inside it (eq. 21).
    for k in (1, 2):
        exact, conservative = summary[f"path_{k}_time_optimal_s"], summary[f"path_{k}_time_s"]
        assert 0 < exact <= conservative, (k, exact, conservative)
        # Fig. 9's exact profile is time_optimal's on the path's waypoints (301 points).
        best = time_optimal(
            paper_planar(), np.deg2rad(PATHS_DEG[f"Path {k}"]), 301, with_forces=False
        )
        assert exact == pytest.approx(best.duration, rel=1e-12)
    report = (out / "report.md").read_text()
    for k in (1, 2):
        row = f"| Path {k} | {summary[f'path_{k}_time_s']:.3f} s | "
        assert row + f"{summary[f'path_{k}_time_optimal_s']:.3f} s |" in report, k
    listed = re.findall(r"\]\(([^)]+\.(?:png|pdf))\)", report)
    assert listed, "report.md lists no figures"
    for name in listed:
        assert (out / name).is_file(), name
        assert (out / name).with_suffix(".pdf").is_file(), name  # every figure in both
    assert "planar: SW 87.1 %" in result.stdout


def test_paper_bad_step(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    assert_usage_error(invoke("paper", "--out", str(out), "--spatial-step", "0"), "--spatial-step")
    assert not out.exists()


def _point_mass() -> Robot:
    """A point mass on P_XZ held by three cables: M is constant, so kappa = 0 everywhere;
    at z = -1 m the platform sits on cable 3's base point (a zero-length cable)."""
    inertia = ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.01))
    link = Link("mass", "P_XZ", mass=1.0, inertia=inertia)
    bases = ((-1.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, 0.0, -1.0))
    cables = tuple(
        Cable(f"c{i}", (Attachment(0, b), Attachment(1, (0.0, 0.0, 0.0))), 0.0, 100.0)
        for i, b in enumerate(bases, start=1)
    )
    return Robot("point-mass", (link,), cables, gravity=(0.0, 0.0, -9.81))


def test_pose_json_is_strict_where_numbers_are_not_finite(tmp_path: Path) -> None:
    """kappa = 0 gives an infinite speed bound and a zero-length cable NaN metrics: both
    are null in the JSON, each with a note saying why, and strict parsers accept it."""
    path = tmp_path / "point_mass.toml"
    save(_point_mass(), path)
    result = invoke("pose", str(path), "--q", "0,0", "--json")
    assert result.exit_code == 0, result.output
    assert "Infinity" not in result.stdout and "NaN" not in result.stdout
    out = strict_json.loads(result.stdout)
    assert out["kappa"] == 0.0 and out["speed_bound"] is None
    assert "kappa = 0" in out["speed_bound_note"]
    assert out["seacm"] > 0 and "seacm_note" not in out
    degenerate = strict_json.loads(invoke("pose", str(path), "--q", "0,-1", "--json").stdout)
    for name in ("seacm", "speed_bound", "wcw", "sw", "pcw"):
        assert degenerate[name] is None, name
        assert "undefined at this pose" in degenerate[f"{name}_note"], name
    assert degenerate["kappa"] == 0.0


CASPR_MODELS = Path(__file__).resolve().parents[2] / "shared" / "caspr-models"
KNTU = CASPR_MODELS / "SCDM/planar_manipulators/KNTU_planar/KNTU_planar_bodies.xml"


@pytest.mark.skipif(not KNTU.is_file(), reason="../shared/caspr-models is not beside the repo")
def test_pose_json_of_a_caspr_robot_with_kappa_zero() -> None:
    """KNTU_planar (a planar platform, x, y, theta) at q = 0: kappa = 0 there."""
    result = invoke("pose", str(KNTU), "--q", "0,0,0", "--json")
    assert result.exit_code == 0, result.output
    out = strict_json.loads(result.stdout)
    assert out["kappa"] == 0.0 and out["speed_bound"] is None and out["speed_bound_note"]
