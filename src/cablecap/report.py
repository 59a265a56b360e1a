"""The paper's two case studies end to end: numbers, figures, summary.json and report.md.

:func:`paper` recomputes Section 5 of Eden et al. (the planar 2-link robot of 5.2 and the
spatial 6-DoF robot of 5.3) and writes every figure as PNG and PDF, ``summary.json`` with
the computed values and ``report.md`` with each published number beside the computed one.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from . import _json, plot, registry, robots, sets
from ._batch import compiled_size, fixed_batch
from ._progress import Progress as Stages
from ._progress import counter, tell
from .controllable_speed import mcs_dataset
from .grid import Grid
from .metrics import evaluate
from .model import Robot
from .multibody import dynamics
from .paths import capability_map, profile, task_scaling
from .timeopt import time_optimal
from .workspace import (
    compiled_batch,
    components,
    evaluate_grid,
    make_grid,
    volume_fraction,
)

#: The paper's published values (Section 5.2; docs/reproduction.md).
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

#: The certified braking MCS of Fig. 10c: directions per pose, and its grid's step (deg),
#: coarser than the 1 degree grid (a braking speed costs ~1 ms a line on 2 cores, see the
#: performance page); its poses are poses of the 1 degree grid.
BRAKING_DIRECTIONS = 16
BRAKING_STEP_DEG = 12.0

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


def _accel_vertices(robot: Robot, q: np.ndarray) -> list[np.ndarray]:
    """Vertices of A_a(q, 0) (eq. 7) at each pose ``q (n, d)``, for Fig. 7. The dynamics
    come from the program that :func:`cablecap.time_optimal` compiles for a path of
    :data:`PATH_POINTS` (its batch size): one compilation for both."""
    with fixed_batch(compiled_size(PATH_POINTS)):
        d = dynamics(robot, q)
    m_inv = np.linalg.inv(d.M)
    gens, centre = -m_inv @ np.swapaxes(d.L, -1, -2), -np.einsum("nij,nj->ni", m_inv, d.G)
    return [
        sets.vertices(g, lo, hi, c)
        for g, lo, hi, c in zip(gens, d.f_min, d.f_max, centre, strict=True)
    ]


#: Fig. 9's caption: what the hatched region is, and why the exact profile may enter it.
FIG9_CAPTION = (
    r"Hatched: $\hat\rho$ = SEACM $-\ \kappa v^2 < 0$, where the conservative estimate "
    "of eq. (21), a lower bound on the acceleration available in every direction (eq. 12), "
    "certifies nothing; it does not mark speeds that are impossible.\nThe exact "
    "time-optimal profile (TOPP-RA) checks the one wrench its motion needs, with its actual "
    "Coriolis term, against the available wrench set W, so it may run inside the hatched "
    "region."
)

#: Points of each resampled path (Figs. 9 and 11; the time-optimal profile uses the same).
PATH_POINTS = 301


class _Background:
    """Two worker threads beside the main one: one for the jobs that do not need the grid
    (their XLA compilation releases the GIL, so they run on the second core while the grid
    evaluates), one that builds and writes every figure in submission order (matplotlib is
    then used from that thread alone)."""

    def __init__(self) -> None:
        self._jobs = ThreadPoolExecutor(1, thread_name_prefix="cablecap-report-jobs")
        self._drawing = ThreadPoolExecutor(1, thread_name_prefix="cablecap-report-figures")
        self._figures: list[Future[tuple[Path, Path]]] = []

    def __enter__(self) -> _Background:
        return self

    def __exit__(self, *exc: object) -> None:
        for pool in (self._jobs, self._drawing):
            pool.shutdown(wait=True, cancel_futures=exc[0] is not None)

    def submit[T](self, job: Callable[[], T]) -> Future[T]:
        return self._jobs.submit(job)

    def figure(
        self, path: Path, draw: Callable[[Figure], object], figsize: tuple[float, float]
    ) -> None:
        """Build a figure of ``figsize`` with ``draw`` and save it as ``path`` .png/.pdf."""

        def job() -> tuple[Path, Path]:
            f = Figure(figsize=figsize)
            draw(f)
            return plot.save(f, path)

        self._figures.append(self._drawing.submit(job))

    def written(self) -> list[Path]:
        """Wait for the figures submitted so far; their files, in submission order."""
        done = [p for fut in self._figures for p in fut.result()]
        self._figures = []
        return done


def _study(
    robot: Robot,
    grid: Grid,
    metrics: tuple[str, ...],
    what: str,
    progress: Stages | None,
    **options: Any,
) -> xr.Dataset:
    """:func:`evaluate_grid` of ``metrics``, its progress counted under ``what``."""
    return evaluate_grid(
        robot, grid, metrics, progress=counter(progress, what, grid.size), **options
    )


def _planar(
    out: Path, log: Progress, bg: _Background, progress: Stages | None
) -> tuple[dict[str, Any], list[Path]]:
    robot = robots.paper_planar()
    q1, q2 = np.deg2rad(Q1_DEG), np.deg2rad(Q2_DEG)
    paths = {n: np.deg2rad(np.asarray(w)) for n, w in PATHS_DEG.items()}
    # Independent of the grid: in the background while it evaluates.
    corners = bg.submit(functools.partial(_accel_vertices, robot, np.stack([q1, q2])))
    # The exact profile, time-optimal in W itself (no forces needed: ~30 ms a path). The
    # paper's paths are polylines of collinear waypoints, so its curve is the one the
    # profile resampled, parametrised by the same arc length: s / s_end is u and
    # ||qdot|| = ||q'|| sd = sd.
    optimal = {
        n: bg.submit(functools.partial(time_optimal, robot, w, PATH_POINTS, with_forces=False))
        for n, w in paths.items()
    }
    step = np.deg2rad(1.0)
    grid = make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
    log(f"planar: {grid.size} poses (1 deg periodic grid)")
    ds = _study(robot, grid, ("seacm", "kappa", "sw", "pcw", "wcw", "mcs"), "planar grid", progress)
    tell(progress, "planar paths and figures")
    # The ball MCS (not a published number) in the background too: numpy, ~1.5 s.
    ball = bg.submit(functools.partial(mcs_dataset, ds, "ball"))
    # The Fig. 7 poses and the paths through the grid's program (its batch size, the same
    # metrics kernel): no new compilation.
    on_grid = compiled_batch(grid)
    with fixed_batch(on_grid):
        at = evaluate(robot, np.stack([q1, q2]), ("seacm", "kappa"))
    s_q, k_q = at["seacm"], at["kappa"]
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
    }

    def fig(name: str, draw: Callable[..., object], *args: object, **kw: object) -> None:
        bg.figure(out / name, lambda f: draw(*args, ax=f.subplots(), **kw), (6.4, 5.2))

    fig("fig6a_sw", plot.condition_map, ds.sw, title="Fig. 6a: static workspace")
    fig("fig6b_wcw", plot.condition_map, ds.wcw, title="Fig. 6b: wrench-closure workspace")
    speeds = (2.0, 4.0, 6.0)
    for i, (tag, qd) in enumerate((("a", Q1_DEG), ("b", Q2_DEG))):
        s, k = s_q[i], k_q[i]
        fig(
            f"fig7{tag}_accel_set",
            lambda *a, i=i, **kw: plot.acceleration_set(corners.result()[i], *a, **kw),
            float(s),
            kappa=float(k),
            speeds=speeds,
            title=f"Fig. 7{tag}: A_a at q = ({qd[0]:g}, {qd[1]:g}) deg, SEACM {float(s):.2f}",
        )
    fig("fig8_seacm", plot.metric_map, ds.seacm, paths=paths, title="Fig. 8: SEACM")
    fig("fig10_mcs", plot.metric_map, ds.mcs, paths=paths, title="Fig. 10: MCS (box)")
    with fixed_batch(on_grid):
        profiles = {n: profile(robot, w, n=PATH_POINTS, mcs=ds.mcs) for n, w in paths.items()}
    fig(
        "fig11_mcs_paths",
        plot.path_profiles,
        {n: (p.u.values, p.mcs.values) for n, p in profiles.items()},
        ylabel="MCS V_max [rad/s]",
        title="Fig. 11: MCS along the paths",
    )
    panels = []
    for name, p in profiles.items():
        key = name.lower().replace(" ", "_")
        ts = task_scaling(
            p.s.values, p.seacm.values, p.kappa.values, p.curvature.values, mcs=p.mcs.values
        )
        best = optimal[name].result()
        exact = np.linalg.norm(best.qdot, axis=1)
        summary[f"{key}_time_s"] = ts.duration
        summary[f"{key}_time_optimal_s"] = best.duration
        summary[f"{key}_min_seacm"] = float(p.seacm.min())
        # Speeds up to the exact profile's peak: it runs far above the region where the
        # conservative estimate (eq. 21) is non-negative, which is the point of the figure.
        top = max(8.0, float(np.ceil(1.05 * exact.max())))
        speeds_grid = np.linspace(0.0, top, 401)
        panels.append((name, p, ts, best, exact, speeds_grid, capability_map(p, speeds_grid)))

    def fig9(f: Figure) -> None:
        f.set_layout_engine("constrained")
        axes = np.atleast_1d(f.subplots(1, len(panels)))
        for ax, (name, p, ts, best, exact, speeds_grid, rho) in zip(axes, panels, strict=True):
            plot.capability_map(
                p.u.values,
                speeds_grid,
                rho.values,
                ax=ax,
                profile=(p.u.values, ts.speed),
                profile_label="task scaling (eq. 21, MCS cap)",
                title=f"Fig. 9: {name}, eq. (21) {ts.duration:.2f} s, exact {best.duration:.2f} s",
            )
            plot.overlay_profile(
                ax, best.s / best.s[-1], exact, label="time-optimal (exact, in W)", gid="exact"
            )
        f.supxlabel(FIG9_CAPTION, fontsize="small")

    bg.figure(out / "fig9_capability", fig9, (13, 4.8))
    ds["mcs_ball"] = ball.result()
    summary["mcs_max_ball"] = float(ds.mcs_ball.max())
    summary["mcs_ball_argmax_deg"] = _argmax_deg(ds.mcs_ball)
    fig("fig10b_mcs_ball", plot.metric_map, ds.mcs_ball, paths=paths, title="MCS (Euclidean ball)")
    braking = _braking(robot, ds, progress)
    summary.update(_braking_summary(braking))
    draw = functools.partial(_braking_figure, braking, BRAKING_DIRECTIONS)
    bg.figure(out / "fig10c_braking_mcs", draw, (15, 4.6))
    braking.to_netcdf(out / "planar_braking.nc")
    ds.to_netcdf(out / "planar.nc")
    return summary, [out / "planar.nc", out / "planar_braking.nc", *bg.written()]


def _braking(robot: Robot, ds: xr.Dataset, progress: Stages | None) -> xr.Dataset:
    """The certified braking MCS on the coarse grid of :data:`BRAKING_STEP_DEG`, with
    Algorithm 1's MCS of the 1 degree grid ``ds`` at the same poses."""
    step = np.deg2rad(BRAKING_STEP_DEG)
    grid = make_grid(robot, {"q1": (-np.pi, np.pi, step), "q2": (-np.pi, np.pi, step)})
    got = _study(
        robot,
        grid,
        ("braking_mcs",),
        "planar braking speeds",
        progress,
        braking_directions=BRAKING_DIRECTIONS,
    )
    # The 1 degree grid's values at these poses (nearest: the same angles up to rounding).
    at = ds.mcs.sel(q1=got.q1.values, q2=got.q2.values, method="nearest")
    got["mcs"] = (got.braking_mcs.dims, at.values, dict(ds.mcs.attrs))
    return got


def _braking_summary(ds: xr.Dataset) -> dict[str, Any]:
    """Fig. 10c's numbers: the braking MCS's maximum and where, and how it compares with
    Algorithm 1's MCS where that is positive."""
    positive = (ds.mcs > 0).values
    ratio = (ds.braking_mcs / ds.mcs).values[positive]
    return {
        "braking_directions": BRAKING_DIRECTIONS,
        "braking_step_deg": BRAKING_STEP_DEG,
        "braking_mcs_max": float(ds.braking_mcs.max()),
        "braking_mcs_argmax_deg": _argmax_deg(ds.braking_mcs),
        "braking_mcs_ratio_median": float(np.nanmedian(ratio)),
        "braking_mcs_ratio_min": float(np.nanmin(ratio)),
        "braking_below_mcs_fraction": float(np.mean(ratio < 1.0)),
    }


def _braking_figure(ds: xr.Dataset, k: int, f: Figure) -> None:
    """Fig. 10c: Algorithm 1's MCS, the certified braking MCS and their ratio."""
    f.set_layout_engine("constrained")
    axes = f.subplots(1, 3)
    plot.metric_map(ds.mcs, ax=axes[0], title=f"Algorithm 1 MCS, max {float(ds.mcs.max()):.2f}")
    plot.metric_map(
        ds.braking_mcs,
        ax=axes[1],
        title=f"braking MCS ({k} directions), max {float(ds.braking_mcs.max()):.2f}",
    )
    ratio = (ds.braking_mcs / ds.mcs).where(ds.mcs > 0).rename("ratio")
    ratio.attrs = {"long_name": "braking MCS / Algorithm 1 MCS", "units": "1"}
    plot.metric_map(ratio, ax=axes[2], cmap="magma", title="ratio (where MCS > 0)")
    f.suptitle("Fig. 10c: how conservative Algorithm 1 is (braking along straight lines)")


def _spatial(
    out: Path, step: float, log: Progress, bg: _Background, progress: Stages | None
) -> tuple[dict[str, Any], list[Path]]:
    robot = robots.paper_spatial()
    grid = make_grid(
        robot,
        {"x": (0, 1, step), "y": (0, 1, step), "z": (0, 1, step)},
        fixed={"a": 0.0, "b": 0.0, "c": 0.0},
    )
    log(f"spatial: {grid.size} poses ({step} m grid, zero rotation)")
    ds = _study(
        robot, grid, ("seacm", "kappa", "sw", "wcw", "mcs", "ifw"), "spatial grid", progress
    )
    # Where the WCW's cables also stay clear of each other (the paper's cables have no
    # diameter: touching is not interfering).
    free_wcw = ds.wcw & ds.ifw
    tell(progress, "spatial figures")
    summary = {
        "spatial_step_m": step,
        "spatial_poses": grid.size,
        "spatial_sw_fraction": volume_fraction(ds.sw),
        "spatial_wcw_fraction": volume_fraction(ds.wcw),
        "spatial_ifw_fraction": volume_fraction(ds.ifw),
        "spatial_ifw_wcw_fraction": volume_fraction(free_wcw),
        "spatial_ifw_wcw_components": components(free_wcw),
        "spatial_invalid_poses": int((~ds.valid).sum()),
        "spatial_seacm_max": float(ds.seacm.max()),
        "spatial_mcs_max": float(ds.mcs.max()),
    }
    ds.to_netcdf(out / "spatial.nc")
    zs = np.round(np.linspace(0.2, 0.8, 6) / step) * step
    for name, var, boolean in (
        ("fig13_spatial_seacm", ds.seacm, False),
        ("fig14_spatial_wcw", ds.wcw, True),
        ("fig15_spatial_mcs", ds.mcs, False),
    ):

        def draw(
            f: Figure, name: str = name, var: xr.DataArray = var, boolean: bool = boolean
        ) -> None:
            f.set_layout_engine("constrained")
            axes = f.subplots(2, 3, sharex=True, sharey=True)
            head = f"{name.split('_')[0].replace('fig', 'Fig. ')}: x-y slices at a = b = c = 0"
            if not boolean:
                mixed = plot.units_text(registry.readable(str(var.attrs["units"])))
                head += (
                    f"\n{str(var.name).upper()} [{mixed}]: one Euclidean norm over "
                    "x, y, z (m) and a, b, c (rad) components (eq. 9; the paper's footnote d)"
                )
            plot.slices(var, along="z", at=zs.tolist(), axes=axes, boolean=boolean, title=head)
            for ax in axes.flat:  # shared axes: tick labels on the outer panels only
                ax.label_outer()

        bg.figure(out / name, draw, (13, 8))
    return summary, [out / "spatial.nc", *bg.written()]


def _braking_text(summary: dict[str, Any]) -> str:
    """report.md's paragraph on the certified braking MCS (Fig. 10c)."""
    where = "({:g}, {:g}) deg".format(*summary["braking_mcs_argmax_deg"])
    return (
        "Certified braking MCS (Fig. 10c, not in the paper, which names a less conservative "
        "MCS as its future work): at each pose the least, over "
        f"{summary['braking_directions']} directions of joint space, of the speed from which "
        "the robot comes to rest along the straight line in that direction with every cable "
        "force within its bounds (controllable sets in the phase plane), on a "
        f"{summary['braking_step_deg']:g} degree grid. "
        f"Its maximum is {summary['braking_mcs_max']:.2f} rad/s at {where}, against "
        f"{summary['mcs_max']:.2f} rad/s for Algorithm 1; where Algorithm 1's MCS is "
        "positive, the braking MCS is a median "
        f"{summary['braking_mcs_ratio_median']:.2f} times it (least "
        f"{summary['braking_mcs_ratio_min']:.2f}; below it at "
        f"{100 * summary['braking_below_mcs_fraction']:.1f} % of those poses). It certifies "
        "braking along straight lines in the directions evaluated, not in the directions "
        "between them: Algorithm 1 certifies every direction, by a bound."
    )


def _report_md(summary: dict[str, Any], files: list[Path], out: Path) -> Path:
    def pct(x: float) -> str:
        return f"{100 * x:.1f} %"

    # The spatial robot's coordinates mix m and rad: SEACM and MCS in both (mixed).
    units = registry.units(robots.paper_spatial().units)
    accel, speed = (
        registry.readable(units[k]).replace(", mixed", " (mixed)") for k in ("accel", "speed")
    )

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
        "Capabilities for Cable-Driven Robots*, Section 5. Conventions: cablecap's "
        "docs/reproduction.md.",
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
        "(not published: the paper gives the box MCS only); "
        "rest-to-rest traversal times of the two paths below. The paper plots its two paths "
        "without coordinates; the paths here are our own choice (see `report.PATHS_DEG`).",
        "",
        _braking_text(summary),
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
        f"| interference-free volume fraction (cables apart) | "
        f"{pct(summary['spatial_ifw_fraction'])} |",
        f"| WCW and interference-free | {pct(summary['spatial_ifw_wcw_fraction'])} in "
        f"{summary['spatial_ifw_wcw_components']} connected region(s) |",
        f"| SEACM maximum | {summary['spatial_seacm_max']:.2f} {accel} |",
        f"| MCS maximum | {summary['spatial_mcs_max']:.3f} {speed} |",
        "",
        "Units: the coordinates mix metres (x, y, z) and radians (a, b, c), so the "
        "SEACM, the radius of a ball in the 6-D acceleration space, is in m/s^2 and rad/s^2 "
        "at once, and the MCS, a bound on the 6-D speed norm, in m/s and rad/s: each is "
        "one Euclidean norm whose translational and rotational components are added as "
        "plain numbers (the paper's footnote d), a value in neither unit alone.",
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


def paper(
    out: str | Path,
    spatial_step: float = 0.01,
    log: Progress | None = None,
    *,
    progress: Stages | None = None,
) -> PaperResult:
    """Run both case studies and write figures, ``summary.json`` and ``report.md`` to ``out``.

    ``log(message)`` gets a line as each study starts and ends; ``progress(stage, done,
    total)`` the stages (:mod:`cablecap._progress`): each grid pose by pose, the paths and
    figures, the summary.
    """
    say = log or (lambda _msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with _Background() as bg:
        summary, files = _planar(out, say, bg, progress)
        summary["planar_time_s"] = time.perf_counter() - t0
        say(f"planar done in {summary['planar_time_s']:.1f} s")
        spatial, more = _spatial(out, spatial_step, say, bg, progress)
        tell(progress, "figures")
    summary.update(spatial)
    files.extend(more)
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["published"] = PUBLISHED
    tell(progress, "summary and report")
    (out / "summary.json").write_text(_json.dumps(summary))
    files.append(out / "summary.json")
    files.append(_report_md(summary, files, out))
    return PaperResult(summary, tuple(files))
