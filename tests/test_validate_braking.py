"""The braking check by simulation (:func:`cablecap.validate.check_braking`, issue 25 item
4) on both paper robots: certified speeds pass from both sides, planted ones fail, and
``cablecap validate-mcs --braking`` reports it.

The pairs are fixed lines whose certified speed at n = 60 points is within 1 % of the
finer certificate's at 4 x 60 (measured: at most 0.6 % below it). Not every line is
(measured before the horizon search changed: at n = 60 most random spatial lines were 2
to 10 % short of it), and the check counts those as not tight (that is what it is for).
n = 60 keeps both certificates at most 256 points a line: one compiled batch size of the
dynamics (compiling is most of this file's time).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import strict_json
from cablecap import InputError, braking_speed, robots
from cablecap.cli import app
from cablecap.validate import BrakingValidation, check_braking, validate_braking

PLANAR = robots.paper_planar()
SPATIAL = robots.paper_spatial()

PLANAR_Q = np.array([[1.83, 1.85], [-2.71, 3.0], [0.91, -1.59], [2.39, 2.07]])
PLANAR_U = np.array([[0.41, 0.83], [-0.04, -0.3], [-1.05, -0.4], [0.22, -1.11]])

SPATIAL_Q = np.array([[0.53, 0.8, 0.68, 0.02, -0.09, -0.02], [0.49, 0.34, 0.35, 0.0, 0.05, -0.04]])
SPATIAL_U = np.array(
    [[-0.9, 0.16, 2.24, -0.83, -0.62, 0.21], [-0.22, -1.62, -0.49, 0.16, -1.25, 0.07]]
)

N = 60


def _assert_sound_and_tight(out: BrakingValidation, pairs: int) -> None:
    """Every pair stops from 0.99 v, the finer certificate is below 1.01 v, and the most
    decelerating forces fail from 1.01 v."""
    assert out.pairs == pairs and out.skipped == 0
    assert out.below_stopped == pairs and out.below_failed == 0
    assert out.worst_line_error < 1e-9
    assert out.tight == pairs and out.worst_ratio < 1.01
    assert out.above_failed == pairs and out.above_stopped == 0
    assert out.violations == 0


def test_certified_planar_speeds_hold_below_and_fail_above() -> None:
    out = check_braking(PLANAR, PLANAR_Q, PLANAR_U, n=N)
    _assert_sound_and_tight(out, 4)
    # From 1.01 v the LP runs out of forces: the planar robot cannot stay on the line.
    assert out.above_violated == 4 and 0 < out.least_excess < np.inf


def test_certified_spatial_speeds_hold_below_and_fail_above() -> None:
    _assert_sound_and_tight(check_braking(SPATIAL, SPATIAL_Q, SPATIAL_U, n=N), 2)


def test_planted_speeds_are_caught() -> None:
    """10 % too fast: the robot cannot brake from 0.99 of it; 10 % too slow: the finer
    certificate is above 1.01 of it and the most decelerating forces stop the robot."""
    u = PLANAR_U / np.linalg.norm(PLANAR_U, axis=1, keepdims=True)
    v = np.array(
        [braking_speed(PLANAR, q, k[None], n=N).speed[0] for q, k in zip(PLANAR_Q, u, strict=True)]
    )
    out = check_braking(PLANAR, PLANAR_Q, PLANAR_U, n=N, speed=v * [1.1, 0.9, 1.1, 0.9])
    assert out.below_failed == 2 and out.below_violated == 2
    assert out.not_tight == 2 and out.above_stopped == 2
    assert out.violations == 6


def test_input_errors_name_the_culprit() -> None:
    q, u = PLANAR_Q[:2], PLANAR_U[:2]
    with pytest.raises(InputError, match="directions must be"):
        check_braking(PLANAR, q, u[:1])
    with pytest.raises(InputError, match="directions must be"):
        check_braking(PLANAR, q, [[1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(InputError, match="q must be"):
        check_braking(PLANAR, q[0], u[0])
    with pytest.raises(InputError, match="margin"):
        check_braking(PLANAR, q, u, margin=0.5)
    with pytest.raises(InputError, match="refine"):
        check_braking(PLANAR, q, u, refine=1)
    with pytest.raises(InputError, match="speed must be"):
        check_braking(PLANAR, q, u, speed=[1.0, -1.0])
    with pytest.raises(InputError, match="seacm"):
        validate_braking(PLANAR, xr.Dataset())


#: A coarse planar grid: the CLI draws its poses there.
GRID = ["--axis", "q1=-180:180:15", "--axis", "q2=-180:180:15", "--deg"]


def test_validate_mcs_braking_command() -> None:
    run = CliRunner().invoke(
        app, ["validate-mcs", "paper-planar", "--braking", "--samples", "1", *GRID, "--json"]
    )
    assert run.exit_code == 0, run.output
    out = strict_json.loads(run.stdout)
    assert out["pairs"] + out["skipped"] == 1 and out["grid_poses"] == 24 * 24
    assert out["below_failed"] == 0  # the sound side holds at any resolution
    fields = set(BrakingValidation.__dataclass_fields__)
    assert fields | {"robot", "grid_poses", "wall_time_s"} <= set(out)
    text = CliRunner().invoke(
        app, ["validate-mcs", "paper-planar", "--braking", "--samples", "1", *GRID, "--quiet"]
    )
    assert text.exit_code == 0, text.output
    lines = text.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith("paper-planar: ")
    assert "pairs at their certified braking speed v" in lines[0]


@pytest.mark.parametrize(
    ("args", "culprit"),
    [
        (["--braking", "--directions", "3"], "at least 2 d = 4"),
        (["--directions", "8"], "--braking"),
    ],
)
def test_a_bad_braking_option_is_one_line(args: list[str], culprit: str) -> None:
    run = CliRunner().invoke(app, ["validate-mcs", "paper-planar", *args])
    assert run.exit_code == 2
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("cablecap: error: ") and culprit in lines[0]
