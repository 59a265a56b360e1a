"""Figures of the paper's Section 5 from cablecap results.

Every helper draws on a given Matplotlib ``ax`` (or ``axes`` for the multi-panel one),
creating a figure when none is given, and returns what it drew on; nothing here shows,
prints or changes global settings, so callers and tests choose the backend.

- :func:`condition_map`: a boolean workspace condition over two coordinates (Fig. 6).
- :func:`metric_map`: a float metric over two coordinates with optional paths (Figs. 8, 10).
- :func:`acceleration_set`: A_a(q, 0), the capability circle and Coriolis circles (Fig. 7).
- :func:`capability_map`: the ACM estimate over path parameter and speed (Fig. 9).
- :func:`path_profiles`: a quantity along several paths (Fig. 11).
- :func:`overlay_profile`: one more speed profile on a drawn map, added to its legend.
- :func:`phase_plane`: path speed over the path, the exact limit curve and profiles.
- :func:`tension_profiles`: cable forces over time with their bounds.
- :func:`tracking_error`: a closed-loop motion's tracking error over time.
- :func:`robot`: the robot at a pose, its shapes, obstacles and closest pair.
- :func:`slices`: x-y slices of a 3-D result at several heights (Figs. 13-15).
- :func:`save`: PNG and PDF side by side; :func:`units_text`, :func:`pose_text`: labels.

Coordinates whose ``units`` attribute is ``"rad"`` are shown in degrees.
"""

from __future__ import annotations

from ._maps import capability_map, condition_map, metric_map, slices
from ._motion import (
    overlay_profile,
    path_profiles,
    phase_plane,
    tension_profiles,
    tracking_error,
)
from ._robot import robot
from ._sets import acceleration_set
from ._style import (
    BLANK_COLOR,
    CONDITION_COLORS,
    ENDS,
    NEGATIVE_LABEL,
    PATH_COLORS,
    STARTS,
    pose_text,
    save,
    units_text,
)

__all__ = [
    "BLANK_COLOR",
    "CONDITION_COLORS",
    "ENDS",
    "NEGATIVE_LABEL",
    "PATH_COLORS",
    "STARTS",
    "acceleration_set",
    "capability_map",
    "condition_map",
    "metric_map",
    "overlay_profile",
    "path_profiles",
    "phase_plane",
    "pose_text",
    "robot",
    "save",
    "slices",
    "tension_profiles",
    "tracking_error",
    "units_text",
]
