"""A hand-built hybrid robot shared by the tests: planar, an actuated carriage (P_X)
carrying an actuated arm (R_Y) carrying an unactuated link (R_Y) that three cables pull."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cablecap import Attachment, Cable, Link, Robot

TAU_MIN, TAU_MAX = np.array([-30.0, -4.0]), np.array([30.0, 8.0])


def hybrid() -> Robot:
    rod = ((0.02, 0.0, 0.0), (0.0, 0.02, 0.0), (0.0, 0.0, 0.001))
    links = (
        Link("carriage", "P_X", mass=2.0, inertia=rod, tau_min=(-30.0,), tau_max=(30.0,)),
        Link(
            "arm",
            "R_Y",
            parent=1,
            mass=1.0,
            com=(0.0, 0.0, 0.25),
            inertia=rod,
            tau_min=(-4.0,),
            tau_max=(8.0,),
        ),
        Link(
            "tip",
            "R_Y",
            parent=2,
            location=(0.0, 0.0, 0.5),
            mass=0.5,
            com=(0.0, 0.0, 0.1),
            inertia=rod,
        ),
    )
    anchors = ((-1.0, 0.0, 1.5), (1.0, 0.0, 1.5), (0.0, 0.0, -0.5))
    on_tip = ((-0.05, 0.0, 0.2), (0.05, 0.0, 0.2), (0.0, 0.0, 0.0))
    cables = tuple(
        Cable(f"c{i}", (Attachment(0, a), Attachment(3, b)), 2.0, 60.0)
        for i, (a, b) in enumerate(zip(anchors, on_tip, strict=True))
    )
    return Robot("hybrid planar", links, cables, gravity=(0.0, 0.0, -9.81))


def passive(robot: Robot, *names: str) -> Robot:
    """``robot`` with the actuators of the joints ``names`` removed (all when none is
    named): those joints become passive."""
    links = tuple(
        replace(lk, tau_min=None, tau_max=None) if not names or lk.name in names else lk
        for lk in robot.links
    )
    return replace(robot, name=robot.name + " (fewer actuators)", links=links)
