"""The paper's two case studies end to end: numbers, figures, summary.json and report.md.

:func:`paper` recomputes Section 5 of Eden et al. (the planar 2-link robot of 5.2 and the
spatial 6-DoF robot of 5.3) and writes every figure as PNG and PDF, ``summary.json`` with
the computed values and ``report.md`` with each published number beside the computed one.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from . import plot, robots, sets
from .dynamics import dynamics
from .metrics import kappa as kappa_at
from .metrics import seacm as seacm_at
from .model import Robot
from .paths import capability_map, profile, task_scaling
from .timeopt import time_optimal
from .workspace import components, evaluate_grid, make_grid, volume_fraction

#: The paper's published values (Section 5.2; REPRODUCTION.md).
PUBLISHED: dict[str, Any] = {
    "sw_fraction": 0.871,
    "sw_components": 1,
    "wcw_fraction": 0.674,
    "wcw_components": 2,
    "seacm_q2": 141.91,
    "seacm_max": 187.42,
    "seacm_argmax_deg": [-139.0, -170.0],
    "mcs_max": 7.69,
    "mcs_argmax_deg": [0.0, 180.0],
}

#: Poses of Fig. 7 (degrees).
Q1_DEG = (-30.0, -15.0)
Q2_DEG = (0.0, 150.0)

#: The two example paths of Figs. 8-11 (degrees). The paper draws them but gives no
#: coordinates; these join the same two poses, Path 1 through the middle of the joint
#: space and Path 2 the short way across the +-180 deg seams.
PATHS_DEG = {
    "Path 1": ((-150.0, 120.0), (0.0, 0.0), (150.0, -120.0)),
    "Path 2": ((-150.0, 120.0), (150.0, -120.0)),
}

Progress = Callable[[str], None]


@dataclass(frozen=True)
class PaperResult:
    """What :func:`paper` computed: the summary dict and the files it wrote."""

    summary: dict[str, Any]
    files: tuple[Path, ...]


def _argmax_deg(da: xr.DataArray) -> list[float]:
    idx = np.unravel_index(int(np.nanargmax(da.values)), da.shape)
    return [round(float(np.rad2deg(da[d].values[i])), 6) for d, i in zip(da.dims, idx, strict=True)]


def _accel_vertices(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Vertices of A_a(q, 0) (eq. 7) for Fig. 7."""
    d = dynamics(robot, q)
    m_inv = np.linalg.inv(d.M)
    return sets.vertices(-m_inv @ d.L.T, d.f_min, d.f_max, -m_inv @ d.G)


def _planar(out: Path, log: Progress) -> tuple[dict[str, Any], list[Path]]:
    robot = robots.paper_planar()
    step = np.deg2rad(1.0)
    grid = make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
    log(f"planar: {grid.size} poses (1 deg periodic grid)")
    ds = evaluate_grid(robot, grid, ("seacm", "kappa", "sw", "pcw", "wcw", "mcs", "mcs_ball"))
    q1, q2 = np.deg2rad(Q1_DEG), np.deg2rad(Q2_DEG)
    s_q = seacm_at(robot, np.stack([q1, q2]))
    k_q = kappa_at(robot, np.stack([q1, q2]))
    summary = {
        "sw_fraction": volume_fraction(ds.sw),
        "sw_components": components(ds.sw),
        "wcw_fraction": volume_fraction(ds.wcw),
        "wcw_components": components(ds.wcw),
        "pcw_fraction": volume_fraction(ds.pcw),
        "pcw_components": components(ds.pcw),
        "seacm_q1": float(s_q[0]),
        "seacm_q2": float(s_q[1]),
        "kappa_q2": float(k_q[1]),
        "seacm_max": float(ds.seacm.max()),
        "seacm_argmax_deg": _argmax_deg(ds.seacm),
        "mcs_max": float(ds.mcs.max()),
        "mcs_argmax_deg": _argmax_deg(ds.mcs),
        "mcs_max_ball": float(ds.mcs_ball.max()),
        "mcs_ball_argmax_deg": _argmax_deg(ds.mcs_ball),
    }
    ds.to_netcdf(out / "planar.nc")
    files = [out / "planar.nc"]
    import matplotlib.pyplot as plt

    def fig(name: str, draw: Callable[..., object], *args: object, **kw: object) -> None:
        f, ax = plt.subplots(figsize=(6.4, 5.2))
        draw(*args, ax=ax, **kw)
        files.extend(plot.save(f, out / name))
        plt.close(f)

    fig("fig6a_sw", plot.condition_map, ds.sw, title="Fig. 6a: static workspace")
    fig("fig6b_wcw", plot.condition_map, ds.wcw, title="Fig. 6b: wrench-closure workspace")
    speeds = (2.0, 4.0, 6.0)
    for tag, q, qd, s, k in (("a", q1, Q1_DEG, s_q[0], k_q[0]), ("b", q2, Q2_DEG, s_q[1], k_q[1])):
        fig(
            f"fig7{tag}_accel_set",
            plot.acceleration_set,
            _accel_vertices(robot, q),
            float(s),
            kappa=float(k),
            speeds=speeds,
            title=f"Fig. 7{tag}: A_a at q = ({qd[0]:g}, {qd[1]:g}) deg, SEACM {float(s):.2f}",
        )
    paths = {n: np.deg2rad(np.asarray(w)) for n, w in PATHS_DEG.items()}
    fig("fig8_seacm", plot.metric_map, ds.seacm, paths=paths, title="Fig. 8: SEACM")
    fig("fig10_mcs", plot.metric_map, ds.mcs, paths=paths, title="Fig. 10: MCS (box)")
    fig("fig10b_mcs_ball", plot.metric_map, ds.mcs_ball, paths=paths, title="MCS (Euclidean ball)")
    profiles = {n: profile(robot, w, n=301, mcs=ds.mcs) for n, w in paths.items()}
    fig(
        "fig11_mcs_paths",
        plot.path_profiles,
        {n: (p.u.values, p.mcs.values) for n, p in profiles.items()},
        ylabel="MCS V_max (rad/s)",
        title="Fig. 11: MCS along the paths",
    )
    f, axes = plt.subplots(1, len(profiles), figsize=(13, 4.8))
    for ax, (name, p) in zip(np.atleast_1d(axes), profiles.items(), strict=True):
        key = name.lower().replace(" ", "_")
        ts = task_scaling(
            p.s.values, p.seacm.values, p.kappa.values, p.curvature.values, p.mcs.values
        )
        # The exact profile, time-optimal in W itself (no forces needed: ~30 ms a path).
        # The paper's paths are polylines of collinear waypoints, so its curve is the one
        # the profile resampled, parametrised by the same arc length: s / s_end is u and
        # ||qdot|| = ||q'|| sd = sd.
        best = time_optimal(robot, paths[name], n=p.sizes["s"], with_forces=False)
        exact = np.linalg.norm(best.qdot, axis=1)
        summary[f"{key}_time_s"] = ts.duration
        summary[f"{key}_time_optimal_s"] = best.duration
        summary[f"{key}_min_seacm"] = float(p.seacm.min())
        # Speeds up to the exact profile's peak: it runs far above the region where the
        # conservative estimate (eq. 21) is non-negative, which is the point of the figure.
        top = max(8.0, float(np.ceil(1.05 * exact.max())))
        speeds_grid = np.linspace(0.0, top, 401)
        rho = capability_map(p, speeds_grid)
        plot.capability_map(
            p.u.values,
            speeds_grid,
            rho.values,
            ax=ax,
            profile=(p.u.values, ts.speed),
            title=f"Fig. 9: {name}, eq. (21) {ts.duration:.2f} s, exact {best.duration:.2f} s",
        )
        plot.overlay_profile(
            ax, best.s / best.s[-1], exact, label="time-optimal (exact)", gid="exact"
        )
    files.extend(plot.save(f, out / "fig9_capability"))
    plt.close(f)
    return summary, files


def _spatial(out: Path, step: float, log: Progress) -> tuple[dict[str, Any], list[Path]]:
    robot = robots.paper_spatial()
    grid = make_grid(
        robot,
        {"x": (0, 1, step), "y": (0, 1, step), "z": (0, 1, step)},
        fixed={"a": 0.0, "b": 0.0, "c": 0.0},
    )
    log(f"spatial: {grid.size} poses ({step} m grid, zero rotation)")
    ds = evaluate_grid(robot, grid, ("seacm", "kappa", "sw", "wcw", "mcs"))
    summary = {
        "spatial_step_m": step,
        "spatial_poses": grid.size,
        "spatial_sw_fraction": volume_fraction(ds.sw),
        "spatial_wcw_fraction": volume_fraction(ds.wcw),
        "spatial_invalid_poses": int((~ds.valid).sum()),
        "spatial_seacm_max": float(ds.seacm.max()),
        "spatial_mcs_max": float(ds.mcs.max()),
    }
    ds.to_netcdf(out / "spatial.nc")
    files = [out / "spatial.nc"]
    import matplotlib.pyplot as plt

    zs = np.round(np.linspace(0.2, 0.8, 6) / step) * step
    for name, var, boolean in (
        ("fig13_spatial_seacm", ds.seacm, False),
        ("fig14_spatial_wcw", ds.wcw, True),
        ("fig15_spatial_mcs", ds.mcs, False),
    ):
        f, axes = plt.subplots(2, 3, figsize=(13, 8))
        plot.slices(
            var,
            along="z",
            at=zs.tolist(),
            axes=axes,
            boolean=boolean,
            title=f"{name.split('_')[0].replace('fig', 'Fig. ')}: x-y slices",
        )
        files.extend(plot.save(f, out / name))
        plt.close(f)
    return summary, files


def _report_md(summary: dict[str, Any], files: list[Path], out: Path) -> Path:
    def pct(x: float) -> str:
        return f"{100 * x:.1f} %"

    rows = [
        ("SW volume fraction", pct(PUBLISHED["sw_fraction"]), pct(summary["sw_fraction"])),
        ("SW connected regions", "1", str(summary["sw_components"])),
        ("WCW volume fraction", pct(PUBLISHED["wcw_fraction"]), pct(summary["wcw_fraction"])),
        ("WCW connected regions", "2", str(summary["wcw_components"])),
        ("SEACM at q2 = (0, 150) deg", "141.91 rad/s^2", f"{summary['seacm_q2']:.2f} rad/s^2"),
        ("SEACM maximum", "187.42 rad/s^2", f"{summary['seacm_max']:.2f} rad/s^2"),
        (
            "SEACM argmax",
            "(-139, -170) deg",
            "({:g}, {:g}) deg".format(*summary["seacm_argmax_deg"]),
        ),
        ("MCS maximum (box)", "7.69 rad/s", f"{summary['mcs_max']:.2f} rad/s"),
        ("MCS argmax", "(0, 180) deg", "({:g}, {:g}) deg".format(*summary["mcs_argmax_deg"])),
    ]
    lines = [
        "# cablecap: the paper's case studies",
        "",
        "Eden, Lau, Tan, Oetomo, *Available Acceleration Set for the Study of Motion "
        "Capabilities for Cable-Driven Robots*, Section 5. Conventions: REPRODUCTION.md.",
        "",
        "## Planar 2-link, 4-cable robot (Section 5.2)",
        "",
        "| quantity | published | cablecap |",
        "|---|---|---|",
        *[f"| {a} | {b} | {c} |" for a, b, c in rows],
        "",
        f"Also computed: PCW fraction {pct(summary['pcw_fraction'])}; "
        f"SEACM at q1 = (-30, -15) deg {summary['seacm_q1']:.2f} rad/s^2; "
        f"MCS with the Euclidean ball of eq. (19) {summary['mcs_max_ball']:.2f} rad/s "
        "(REPRODUCTION.md: about 8.16); "
        "rest-to-rest traversal times of the two paths below. The paper plots its two paths "
        "without coordinates; the paths here are our own choice (see `report.PATHS_DEG`).",
        "",
        "| path | task scaling (eq. 21, MCS cap; Fig. 9) | time-optimal in W (TOPP-RA) |",
        "|---|---|---|",
        *[
            f"| Path {k} | {summary[f'path_{k}_time_s']:.3f} s | "
            f"{summary[f'path_{k}_time_optimal_s']:.3f} s |"
            for k in (1, 2)
        ],
        "",
        "The task scaling keeps the motion inside the capability hypersphere, a ball inscribed "
        "in the available acceleration set; the time-optimal profile uses the whole available "
        "wrench set (`cablecap.time_optimal`), drawn beside it in Fig. 9.",
        "",
        "## Spatial 6-DoF, 7-cable robot (Section 5.3)",
        "",
        f"Grid {summary['spatial_step_m']} m over the unit cube at zero rotation, "
        f"{summary['spatial_poses']} poses ({summary['spatial_invalid_poses']} flagged: a "
        "cable of zero length). The paper gives no numbers here beyond 'the SW is larger than "
        "the WCW' and 'metrics are larger toward the middle'.",
        "",
        "| quantity | cablecap |",
        "|---|---|",
        f"| SW volume fraction | {pct(summary['spatial_sw_fraction'])} |",
        f"| WCW volume fraction | {pct(summary['spatial_wcw_fraction'])} |",
        f"| SEACM maximum | {summary['spatial_seacm_max']:.2f} |",
        f"| MCS maximum | {summary['spatial_mcs_max']:.3f} |",
        "",
        f"Wall time: {summary['wall_time_s']:.1f} s (planar {summary['planar_time_s']:.1f} s).",
        "",
        "## Figures",
        "",
        *[f"![{p.stem}]({p.name})" for p in files if p.suffix == ".png"],
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def paper(out: str | Path, spatial_step: float = 0.01, log: Progress | None = None) -> PaperResult:
    """Run both case studies and write figures, ``summary.json`` and ``report.md`` to ``out``."""
    say = log or (lambda _msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary, files = _planar(out, say)
    summary["planar_time_s"] = time.perf_counter() - t0
    say(f"planar done in {summary['planar_time_s']:.1f} s")
    spatial, more = _spatial(out, spatial_step, say)
    summary.update(spatial)
    files.extend(more)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["published"] = PUBLISHED
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    files.append(out / "summary.json")
    files.append(_report_md(summary, files, out))
    return PaperResult(summary, tuple(files))
