"""The metric registry is the one place metrics are declared, and the layers stay visible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import typer

import cablecap
from cablecap import registry
from cablecap.cli import app
from cablecap.workspace import evaluate_grid, make_grid

SRC = Path(cablecap.__file__).parent


def test_every_metric_reaches_the_dataset_with_its_declared_attributes() -> None:
    """One evaluate_grid of every metric: each variable carries the registry's long name,
    its dtype follows ``boolean``, and a unit resolved from the robot's coordinates."""
    robot = cablecap.robots.paper_planar()
    grid = make_grid(robot, {"q1": (0.0, 0.3, 0.1), "q2": (2.0, 2.3, 0.1)})
    names = registry.names()
    ds = evaluate_grid(
        robot,
        grid,
        names,
        desired_wrenches=cablecap.box([0.1, 0.1]),
        desired_accelerations=cablecap.box([1.0, 1.0]),
        desired_speed=0.5,
    )
    units = registry.units(robot.units)
    for name in names:
        spec = registry.METRICS[name]
        var = ds[name]
        assert var.attrs["long_name"] == spec.long_name, name
        assert (var.dtype == bool) == spec.boolean, name
        if spec.scope == "desired":  # a condition, beside its margin in the declared unit
            assert var.attrs["units"] == "1", name
            assert ds[f"{name}_margin"].attrs["units"] == units[spec.unit], name
        elif spec.scope == "pose":  # the MCS takes its units from SEACM's: rad/s here too
            assert var.attrs["units"] == units[spec.unit], name
    assert ds["mcs"].attrs["units"] == units["speed"] == "rad/s"


def test_derived_metrics_follow_from_the_kernel_outputs() -> None:
    """sw, pcw and speed_bound computed by evaluate equal the paper's definitions applied
    to the SEACM and kappa it returns (eqs. 14, 17, 18)."""
    robot = cablecap.robots.paper_planar()
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, size=(64, 2))
    out = cablecap.evaluate(robot, q, registry.names("pose"))
    np.testing.assert_array_equal(out["sw"], out["seacm"] >= 0)
    np.testing.assert_array_equal(out["pcw"], out["seacm"] > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.sqrt(np.maximum(out["seacm"], 0) / out["kappa"])
    np.testing.assert_array_equal(out["speed_bound"], want)


def test_the_cli_help_lists_every_metric_and_unknown_ones_are_refused() -> None:
    command = typer.main.get_command(app).commands["workspace"]  # type: ignore[attr-defined]
    (option,) = [p for p in command.params if p.name == "metrics"]
    assert option.help.startswith("comma-separated: " + ",".join(registry.names()) + " ")
    with pytest.raises(cablecap.InputError, match=r"unknown metric\(s\) \['nope'\]"):
        cablecap.evaluate(cablecap.robots.paper_planar(), np.zeros(2), ("seacm", "nope"))


def test_mcs_variables_are_named_by_their_neighbourhood() -> None:
    for shape in ("box", "ball"):
        assert registry.by_neighbourhood(shape).neighbourhood == shape
    assert registry.pose_inputs(["mcs_ball", "sw"]) == ("sw", "seacm", "kappa")
    assert registry.parts(["speed_bound"]) == {"sets", "kappa"}
