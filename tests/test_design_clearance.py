"""Design with a minimum clearance (``optimize(..., min_clearance=)``, ``cablecap design
--min-clearance``): the constraint's values and Jacobian against the workspaces' own
clearance kernel on the robot of each design (central differences), and an optimised
design that meets a minimum its start does not, recomputed from the result's robot."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cablecap
from cablecap import design, robots


@pytest.fixture(scope="module")
def problem():
    # 10 mm cables on the spatial robot; eight poses of a box around the centre.
    robot = robots.paper_spatial().with_cable_diameters(0.01)
    spec = design.Design(robot, vary=(("platform-attachments", 0.05),))
    box = np.array(np.meshgrid([0.4, 0.6], [0.4, 0.6], [0.4, 0.6])).reshape(3, -1).T
    poses = np.concatenate([box, np.zeros((8, 3))], axis=1)
    return spec, poses, design.objective(spec, poses, "worst-seacm")


def _least(spec, x, poses):
    """Per pair, its least clearance over the poses, by cablecap.clearances on the
    validated robot of x (not the design's traced kernel)."""
    return cablecap.clearances(spec.robot_at(x), poses).values.min(axis=0)


def test_constraint_values_and_jacobian_match_the_clearance_kernel(problem):
    spec, poses, obj = problem
    rng = np.random.default_rng(7)
    lower, upper = spec.bounds
    x = spec.x0 + 0.3 * (upper - spec.x0) * rng.uniform(-1, 1, spec.x0.size)
    values, jac = obj.least_clearances(x)
    np.testing.assert_allclose(values, _least(spec, x, poses), rtol=0, atol=1e-12)
    assert jac.shape == (values.size, x.size)
    h = 1e-6
    fd = np.stack(
        [
            (_least(spec, x + h * e, poses) - _least(spec, x - h * e, poses)) / (2 * h)
            for e in np.eye(x.size)
        ],
        axis=1,
    )
    # Pairs apart (clearance a smooth function of the design there).
    apart = values > 1e-3
    assert apart.sum() >= 10
    np.testing.assert_allclose(jac[apart], fd[apart], rtol=0, atol=1e-7)


def test_optimised_design_keeps_the_minimum_clearance(problem):
    spec, poses, obj = problem
    start = float(_least(spec, spec.x0, poses).min())
    limit = start + 0.02
    got = design.optimize(obj, min_clearance=limit, max_iter=8)
    assert got.min_clearance == limit
    assert got.clearance_before == pytest.approx(start, abs=1e-12)
    after = float(cablecap.clearance(got.robot, poses).min())
    assert after == pytest.approx(got.clearance_after, abs=1e-12)
    assert after >= limit - 1e-9 > start
    assert got.after >= got.before  # the objective did not get worse for it


def test_cli_refuses_a_bad_minimum_before_jax():
    code = (
        "import sys\n"
        "from cablecap.cli import main\n"
        "sys.argv = ['cablecap', 'design', 'paper-spatial', '--vary', "
        "'platform-attachments=0.05', '--region', 'x=0.4:0.6:0.2', '--min-clearance', 'nan', "
        "'--out', 'o.toml']\n"
        "try:\n    main()\nexcept SystemExit as e:\n"
        "    print(e.code, 'jax' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.split() == ["2", "False"]
    assert (
        out.stderr.strip()
        == "cablecap: error: --min-clearance must be a finite distance (m), got nan"
    )
