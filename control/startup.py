"""Start-up of a run: identification of the kinematic parameters at the homing pose, and
the ramp-in of the reference (the paper releases both at once; docs/paper/gains.md, "Start-up").

* :func:`kinematic_identifier` — ``identify(x, q) -> θ_k`` from one measured pose X (the
  camera) and the measured actuator positions q at that pose (the encoders after homing),
  by the robot's geometry; nothing of the plant's truth is used. The law calls it once, on
  its first measurement (:class:`control.laws.AdaptConfig`), so every backend does it.
* :func:`ramp_in` — the reference starts at rest at X_d(0), is held there for ``hold_s``
  (regulation at the home pose with the adaptation running), then follows the trajectory
  through a time warp τ(t) whose rate τ' rises smoothly from 0 to 1 over ``ramp_s``: X_d, Ẋ_d
  and Ẍ_d stay continuous, with exact derivatives, instead of starting with the
  trajectory's initial velocity while the robot is at rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from control.robots.base import RobotModel
from control.types import Vector

Identifier = Callable[[Vector, Vector], tuple[float, ...]]


def _identify_kamal(x: Vector, q: Vector) -> tuple[float, ...]:
    """c, d of Kamal-ol-molk from X and the actuator lengths: with the cable lengths from
    the three encoders (British-flag identity, no c or d needed), the anchor (c, 0) of
    cable 5 gives c = x + √(l5² − y²) and the anchor (0, d) of cable 1 gives
    d = y + √(l1² − x²)."""
    from control.robots.kamal import lengths_from_actuators

    px, py = float(x[0]), float(x[1])
    l1, _l3, l5, _l7 = lengths_from_actuators(float(q[0]), float(q[1]), float(q[2]))
    rc = l5 * l5 - py * py
    rd = l1 * l1 - px * px
    if rc <= 0.0 or rd <= 0.0:
        return (math.nan, math.nan)
    return (px + math.sqrt(rc), py + math.sqrt(rd))


#: robots with a start-up identification. The ARAS-Diamond has none: at its homing pose
#: (φ, γ) = (π/2, π/3) with α = β = π/4 the loop constraint u_i·w = cos β is stationary in
#: α (∂(u_i·w)/∂α = cos α sin γ cos(θ_i − φ) − sin α cos γ = 0 there), so cot α is not
#: identifiable from that pose: 1e-4 rad of noise on γ moves the solution by ~2 %.
_IDENTIFIERS: dict[str, Identifier] = {"kamal": _identify_kamal}


def kinematic_identifier(robot: RobotModel) -> Identifier | None:
    """The start-up identification of ``robot``'s θ_k, or None if it has none."""
    return _IDENTIFIERS.get(robot.name)


def ramp_in(sample_many: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
            ts: np.ndarray, hold_s: float, ramp_s: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X_d, Ẋ_d, Ẍ_d) at times ``ts`` of the trajectory P held, then ramped in.

    τ(t) = 0 for t < hold_s; with u = (t − hold_s)/ramp_s ∈ [0, 1], τ' = 3u² − 2u³,
    τ = ramp_s (u³ − u⁴/2), τ'' = 6u(1 − u)/ramp_s; after the ramp τ' = 1 (the trajectory
    runs ``hold_s + ramp_s/2`` late). X_d = P(τ), Ẋ_d = P'(τ) τ', Ẍ_d = P''(τ) τ'² + P'(τ) τ''.

    Raises:
        ValueError: a negative hold or ramp.
    """
    if not (hold_s >= 0.0 and ramp_s >= 0.0):
        raise ValueError(f"startup hold_s={hold_s!r}, ramp_s={ramp_s!r} must be >= 0 s")
    t = np.asarray(ts, dtype=float)
    if ramp_s > 0.0:
        u = np.clip((t - hold_s) / ramp_s, 0.0, 1.0)
        tau = np.where(t >= hold_s + ramp_s, t - hold_s - 0.5 * ramp_s,
                       ramp_s * (u ** 3 - 0.5 * u ** 4))
        rate = np.where(t >= hold_s + ramp_s, 1.0, 3 * u ** 2 - 2 * u ** 3)
        acc = np.where((t > hold_s) & (t < hold_s + ramp_s), 6 * u * (1 - u) / ramp_s, 0.0)
    else:
        tau = np.maximum(t - hold_s, 0.0)
        rate = (t >= hold_s).astype(float)
        acc = np.zeros_like(t)
    p, dp, ddp = sample_many(tau)
    r, a = rate[:, None], acc[:, None]
    return p, dp * r, ddp * r * r + dp * a
