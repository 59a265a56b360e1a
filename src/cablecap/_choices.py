"""Names a user picks among, declared where no JAX is needed to read them.

The command line checks ``--method``, ``--device`` and ``--controller`` against these
before the kernels load. :data:`cablecap.store.DEVICES` is :data:`DEVICES`;
:data:`cablecap.tension_distribution.METHODS` must equal :data:`TENSION_METHODS` and
:func:`check_actuated_method` must refuse what :func:`cablecap.tensions` refuses, in its
words (a test holds them together until ``tensions`` reads them from here).
"""

from __future__ import annotations

from ._errors import InputError
from .model import Robot

#: Devices :func:`cablecap.store.run_grid` accepts (JAX platforms).
DEVICES = ("cpu", "gpu")

#: The tension methods of :func:`cablecap.tensions`.
TENSION_METHODS = ("min_norm", "min_sum", "closed_form", "improved_closed_form")

#: The controllers of :func:`cablecap.track` (:data:`cablecap.tracking.CONTROLLERS` is
#: this tuple).
CONTROLLERS = ("computed_torque", "length_pd")

#: The tension methods that allot a hybrid robot's joint actuators beside its cables (the
#: closed forms distribute cable forces only).
ACTUATED_METHODS = ("min_norm", "min_sum")


def check_actuated_method(robot: Robot, method: str) -> None:
    """:class:`InputError` where ``method`` cannot serve ``robot``: a closed form on a
    hybrid robot, whose joint actuators it would leave out."""
    if not robot.joint_actuators or method in ACTUATED_METHODS:
        return
    names, j = [], 0
    for lk in robot.links:
        dof = lk.joint_type.dof
        if lk.actuated:
            names.append(f"{lk.name} ({', '.join(robot.coordinates[j : j + dof])})")
        j += dof
    raise InputError(
        f"method {method!r} distributes cable forces only, and {robot.name!r} is a hybrid "
        f"robot with joint actuators on {', '.join(names)}: use method='min_norm' "
        "(or 'min_sum'), which include the actuators"
    )
