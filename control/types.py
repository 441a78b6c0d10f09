"""Values exchanged between the control core and the layers above it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

#: a vector argument: a numpy array or any sequence of floats (tuples on the 1 kHz path)
Vector = Sequence[float] | np.ndarray


class Measurement(NamedTuple):
    """What the controller may see at one control tick.

    Attributes:
        t: time of the tick, s.
        x: task-space position as last measured (camera; held between samples),
            SI (m for Kamal-ol-molk, rad for ARAS-Diamond), shape (n,).
        q: actuator positions from the encoders after homing, shape (m,):
            actuator cable lengths in m (cable robots) or joint angles in rad.
        xdot: measured task velocity, shape (n,). Only Remark 1 and the PD
            baseline (which assume a velocity sensor) read it; None otherwise.
    """

    t: float
    x: Vector
    q: Vector
    xdot: Vector | None = None


class Reference(NamedTuple):
    """Desired trajectory sample: X_d, dX_d/dt, d²X_d/dt² at one time, each shape (n,).

    (Measurement and Reference are named tuples: immutable, and cheap to build at 1 kHz.)
    """

    x: Vector
    xd: Vector
    xdd: Vector


@dataclass(slots=True)
class Command:
    """A controller's output for one tick.

    Attributes:
        u: actuator effort, shape (m,): cable tensions in N or joint torques in N·m,
            after tension distribution and saturation.
        nu: the velocity-error signal the law used (observer ν or Slotine-Li S), shape (n,).
        saturated: how many actuators the final saturation clipped this tick.
        feasible: False when the tension distribution found no ℵ meeting
            [u_min, u_max] (the command is then the best compromise, then saturated).
        condition: condition number σ_max/σ_min of the estimated Jᵀ this tick (inf when
            singular); the supervisor stops the run above its limit. 0 = not computed.
    """

    u: np.ndarray
    nu: np.ndarray
    saturated: int = 0
    feasible: bool = True
    condition: float = 0.0
