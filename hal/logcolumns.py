"""The run log's column names: each named by its unit, ``<axis>_<unit>``.

Kept free of imports so that the telemetry writer process, which must not import numpy,
can name the columns as the loop does.
"""

from __future__ import annotations

import re

#: task axes whose coordinate is an angle whatever the robot's task unit: a described
#: robot's orientation (planar th; spatial rx, ry, rz, the rotation vector about home)
ANGLE_AXES = frozenset({"th", "rx", "ry", "rz"})
#: a column named by the robot's task unit before angle axes were named by theirs
#: (``rx_m``, ``e_th_m``, ``nu_rz_m_per_s``, ``ry_true_m``): read as its ``_rad`` name
_LEGACY_ANGLE = re.compile(r"^((?:e_|nu_)?(?:th|rx|ry|rz)(?:_d|_true)?)_m(_per_s)?$")


def axis_unit(axis: str, task_unit: str) -> str:
    """The unit suffix of a task axis's log columns: ``rad`` for an angle axis
    (:data:`ANGLE_AXES`), else the robot's task unit (``m``; the ARAS-Diamond's ``rad``)."""
    return "rad" if axis in ANGLE_AXES else task_unit


def current_name(name: str) -> str:
    """A log column's name as logs are written now: an older log's orientation columns
    (``rx_m``, holding radians) become ``rx_rad``; every other name is returned as is."""
    m = _LEGACY_ANGLE.match(name)
    return f"{m.group(1)}_rad{m.group(2) or ''}" if m else name
