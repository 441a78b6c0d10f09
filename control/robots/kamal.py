"""The Kamal-ol-molk planar cable robot (paper section IV-A; its errata: docs/paper/equations.md).

Geometry (task frame: x right, y up, origin at the bottom-left anchor; gravity −y):
anchors (0, d) for cables 1, 2; (c, d) for 3, 4; (c, 0) for 5, 6; (0, 0) for 7, 8.
Cables form parallelograms, so l1 = l2, l3 = l4, l5 = l6, l7 = l8. Actuator 1 winds
one cable routed as 1, 3, 4; actuator 2 as 2, 7, 8; actuator 3 as 5, 6. The actuator
"position" q_i is the length of cable actuator i has paid out:
q1 = l1 + 2 l3, q2 = l1 + 2 l7, q3 = 2 l5.

Column i of Jᵀ is minus the sum of the unit vectors (X − anchor)/l over actuator
i's cables, each carrying tension u_i — eq. (33) with its transcription slips
corrected; this equals −J_newᵀ L⁻¹ of (35)–(36). Because the cable lengths are
*measured* (from the encoders), Jᵀ is affine in θ_k = [c, d]:

    Jᵀ = Y0 + c·Yc + d·Yd,
    Y0 = −[[x(1/l1 + 2/l3), x(1/l1 + 2/l7), 2x/l5], [y(…same…), y(…), 2y/l5]],
    Yc = [[2/l3, 0, 2/l5], [0, 0, 0]],   Yd = [[0, 0, 0], [1/l1 + 2/l3, 1/l1, 0]].

Dynamics (32): M = m I₂, C = 0, G = [0, m g], F_v = 0; regressor (37):
Y_m = ξ1 + [0, g] (one column, θ_m = [m]).
"""

from __future__ import annotations

import math

import numpy as np

from control.robots.base import ParameterSet, RobotModel

#: standard gravity, m/s²
G0 = 9.81
#: drum radius, m (paper: 3 cm)
DRUM_RADIUS_M = 0.03
#: motor nominal torque 24.4 kg·cm on the 3 cm drum gives 80 N of cable tension
TENSION_MAX_N = 80.0
#: encoder resolution: 30 000 pulses per revolution, ×4 quadrature
ENCODER_PPR = 30_000
ENCODER_COUNTS_PER_REV = 4 * ENCODER_PPR


def lengths_from_actuators(q1: float, q2: float, q3: float) -> tuple[float, float, float, float]:
    """Cable lengths (l1, l3, l5, l7) in m from the three actuator lengths q in m.

    Uses q1 = l1 + 2 l3, q2 = l1 + 2 l7, q3 = 2 l5 and, because the anchors form a
    rectangle, the British-flag identity l1² + l5² = l3² + l7². Substituting gives
    2 l1² + 2 (q1 + q2) l1 + 4 l5² − q1² − q2² = 0, whose positive root is l1.
    Neither c nor d is needed.

    Raises:
        ValueError: the actuator lengths are inconsistent with any pose.
    """
    l5 = 0.5 * q3
    s = q1 + q2
    disc = s * s - 2.0 * (4.0 * l5 * l5 - q1 * q1 - q2 * q2)
    if not (disc >= 0.0) or not math.isfinite(disc):
        raise ValueError(
            f"actuator lengths q=({q1:.6g}, {q2:.6g}, {q3:.6g}) m fit no pose "
            "(discriminant < 0); check homing lengths"
        )
    l1 = 0.5 * (-s + math.sqrt(disc))
    l3 = 0.5 * (q1 - l1)
    l7 = 0.5 * (q2 - l1)
    if not (l1 > 0.0 and l3 > 0.0 and l5 > 0.0 and l7 > 0.0):
        raise ValueError(
            f"actuator lengths q=({q1:.6g}, {q2:.6g}, {q3:.6g}) m give a non-positive "
            f"cable length (l1, l3, l5, l7) = ({l1:.4g}, {l3:.4g}, {l5:.4g}, {l7:.4g}) m"
        )
    return l1, l3, l5, l7


class KamalOlMolk(RobotModel):
    """Kamal-ol-molk: n = 2 task coordinates (x, y) in m, m = 3 cable actuators (N).

    Args:
        c_m, d_m: true frame width and height (the plant's), m. Default (39): 2.16, 1.8.
        mass_kg: true end-effector mass, kg. Default (39): 0.25.
        margin_m: distance from the frame edges inside which ``workspace_ok`` holds.
    """

    name = "kamal"
    n = 2
    m = 3
    task_axes = ("x", "y")
    task_unit = "m"
    actuator_kind = "cable"
    kin_names = ("c", "d")
    dyn_names = ("m",)
    param_units = {"c": "m", "d": "m", "m": "kg"}
    #: C = 0 and F_v = 0: the acceleration depends on position and tension only
    accel_uses_velocity = False

    def __init__(self, c_m: float = 2.16, d_m: float = 1.8, mass_kg: float = 0.25,
                 margin_m: float = 0.1) -> None:
        for key, val, lo in (("c_m", c_m, 0.1), ("d_m", d_m, 0.1), ("mass_kg", mass_kg, 1e-3)):
            if not (math.isfinite(val) and val >= lo):
                raise ValueError(f"{key}={val!r} out of range: must be a finite value >= {lo}")
        self._true = ParameterSet(np.array([c_m, d_m]), np.array([mass_kg]))
        self.margin_m = margin_m
        #: task-space box sampled by control.identify (the frame less the margin)
        self.sample_box = (np.array([margin_m, margin_m]), np.array([c_m - margin_m, d_m - margin_m]))
        self.effort_min = np.zeros(3)
        self.effort_max = np.full(3, TENSION_MAX_N)

    def nominal_parameters(self) -> ParameterSet:
        """Eq. (39): m = 0.25 kg, c = 2.16 m, d = 1.8 m."""
        return ParameterSet(np.array([2.16, 1.8]), np.array([0.25]))

    def true_parameters(self) -> ParameterSet:
        return self._true

    # control side ------------------------------------------------------------
    @staticmethod
    def jt_terms_flat(x: float, y: float, q1: float, q2: float, q3: float) -> tuple[float, ...]:
        """Scalar kernel of :meth:`jt_terms` for the 1 kHz path.

        Returns (a, b, e, f, g, h, p) with Y0 = −[[x a, x b, x e], [y a, y b, y e]],
        Yc = [[f, 0, g], [0, 0, 0]], Yd = [[0, 0, 0], [h, p, 0]], where
        a = 1/l1 + 2/l3, b = 1/l1 + 2/l7, e = 2/l5, f = 2/l3, g = 2/l5, h = a, p = 1/l1.
        """
        l1, l3, l5, l7 = lengths_from_actuators(q1, q2, q3)
        i1 = 1.0 / l1
        f = 2.0 / l3
        e = 2.0 / l5
        a = i1 + f
        return (a, i1 + 2.0 / l7, e, f, e, a, i1)

    def jt_terms(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b, e, f, g, h, p = self.jt_terms_flat(float(x[0]), float(x[1]),
                                                 float(q[0]), float(q[1]), float(q[2]))
        y0 = -np.array([[x[0] * a, x[0] * b, x[0] * e], [x[1] * a, x[1] * b, x[1] * e]])
        yk = np.array([[[f, 0.0, g], [0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0], [h, p, 0.0]]])
        return y0, yk

    def dyn_regressor(self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray,
                      xi2: np.ndarray) -> np.ndarray:
        """Y_m = ξ1 + [0, g] as a (2, 1) column (37)."""
        return np.array([[xi1[0]], [xi1[1] + G0]])

    # plant side ----------------------------------------------------------------
    @staticmethod
    def _lengths_xy(x: float, y: float, c: float, d: float) -> tuple[float, float, float, float]:
        l1 = math.hypot(x, y - d)
        l3 = math.hypot(x - c, y - d)
        l5 = math.hypot(x - c, y)
        l7 = math.hypot(x, y)
        return l1, l3, l5, l7

    def cable_lengths(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """(l1, l3, l5, l7) in m at task position x for frame size params.kin = [c, d]."""
        return np.array(self._lengths_xy(float(x[0]), float(x[1]),
                                         float(params.kin[0]), float(params.kin[1])))

    def actuator_positions(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        l1, l3, l5, l7 = self.cable_lengths(x, params)
        return np.array([l1 + 2.0 * l3, l1 + 2.0 * l7, 2.0 * l5])

    def actuator_function(self, params: ParameterSet):  # noqa: ANN201 - returns a closure
        """A scalar closure (x, y) -> (q1, q2, q3) of :meth:`actuator_positions`."""
        c = float(params.kin[0])
        d = float(params.kin[1])
        hypot = math.hypot

        def ik(x: float, y: float) -> tuple[float, float, float]:
            l1 = hypot(x, y - d)
            return l1 + 2.0 * hypot(x - c, y - d), l1 + 2.0 * hypot(x, y), 2.0 * hypot(x - c, y)

        return ik

    def accel_function(self, params: ParameterSet):  # noqa: ANN201 - returns a closure
        """A scalar closure (x, y, vx, vy, u1, u2, u3) -> (ax, ay) for the plant integrator."""
        c = float(params.kin[0])
        d = float(params.kin[1])
        inv_m = 1.0 / float(params.dyn[0])
        hypot = math.hypot

        def accel(x: float, y: float, vx: float, vy: float,
                  u1: float, u2: float, u3: float) -> tuple[float, float]:
            l1 = hypot(x, y - d)
            l3 = hypot(x - c, y - d)
            l5 = hypot(x - c, y)
            l7 = hypot(x, y)
            # force on the end-effector = Σ u_i · (anchor − X)/l over the cables
            a1 = u1 / l1
            w3 = 2.0 * u1 / l3
            a2 = u2 / l1
            w7 = 2.0 * u2 / l7
            w5 = 2.0 * u3 / l5
            fx = -(a1 + a2) * x - w3 * (x - c) - w7 * x - w5 * (x - c)
            fy = -(a1 + a2) * (y - d) - w3 * (y - d) - w7 * y - w5 * y
            return fx * inv_m, fy * inv_m - G0

        return accel

    def verlet_function(self, params: ParameterSet):  # noqa: ANN201 - returns a closure
        """A scalar closure ``(steps, h, x, y, vx, vy, u1, u2, u3) -> (x, y, vx, vy)``: the
        velocity Verlet of :meth:`sim_backend.plant.Plant._verlet2` over one control period
        with :meth:`accel_function`'s arithmetic inlined (the same operations in the same
        order, so the same bits; one call a period instead of one per substep)."""
        c = float(params.kin[0])
        d = float(params.kin[1])
        inv_m = 1.0 / float(params.dyn[0])
        hypot = math.hypot

        def verlet(steps: int, h: float, x: float, y: float, vx: float, vy: float,
                   u1: float, u2: float, u3: float) -> tuple[float, float, float, float]:
            hh = 0.5 * h
            for i in range(steps + 1):
                l1 = hypot(x, y - d)
                l3 = hypot(x - c, y - d)
                l5 = hypot(x - c, y)
                l7 = hypot(x, y)
                a1 = u1 / l1
                w3 = 2.0 * u1 / l3
                a2 = u2 / l1
                w7 = 2.0 * u2 / l7
                w5 = 2.0 * u3 / l5
                fx = -(a1 + a2) * x - w3 * (x - c) - w7 * x - w5 * (x - c)
                fy = -(a1 + a2) * (y - d) - w3 * (y - d) - w7 * y - w5 * y
                ax = fx * inv_m
                ay = fy * inv_m - G0
                if i:  # the second half kick of substep i
                    vx += hh * ax
                    vy += hh * ay
                if i == steps:
                    return x, y, vx, vy
                vx += hh * ax  # the first half kick and the drift of substep i + 1
                vy += hh * ay
                x += h * vx
                y += h * vy
            return x, y, vx, vy  # not reached (steps >= 1)

        return verlet

    def forward_dynamics(self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray,
                         params: ParameterSet) -> np.ndarray:
        ax, ay = self.accel_function(params)(float(x[0]), float(x[1]), float(xdot[0]),
                                             float(xdot[1]), float(u[0]), float(u[1]),
                                             float(u[2]))
        return np.array([ax, ay])

    # the 1 kHz path and the log ------------------------------------------------
    extra_log_names = ("l1", "l3", "l5", "l7")

    def fast_kernels(self):  # noqa: ANN201 - returns two callables
        """Scalar kernels (jt_flat, ym_flat) for :class:`control.laws.Theorem1Fast`."""
        return _kamal_jt_flat, _kamal_ym_flat

    def extra_log(self, q: np.ndarray) -> tuple[float, float, float, float]:
        """Cable lengths (l1, l3, l5, l7) from the measured actuator lengths, for the log."""
        return lengths_from_actuators(float(q[0]), float(q[1]), float(q[2]))

    def model_bounds(self, dyn_lo: np.ndarray, dyn_hi: np.ndarray) -> dict[str, float]:
        """Bounds for the stability checker: M = m I over the mass box; C = 0; F_v = 0."""
        return {"lambda_min_M": float(dyn_lo[0]), "lambda_max_M": float(dyn_hi[0]),
                "kappa_c": 0.0, "fv_min": 0.0, "fv_max": 0.0}

    def workspace_box(self, margin: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The frame c × d (true size) less ``margin`` on every side, m."""
        c, d = (float(v) for v in self._true.kin)
        return (margin, margin), (c - margin, d - margin)

    def workspace_ok(self, x: np.ndarray) -> bool:
        (x_lo, y_lo), (x_hi, y_hi) = self.workspace_box(self.margin_m)
        return bool(np.all(np.isfinite(x)) and x_lo <= x[0] <= x_hi and y_lo <= x[1] <= y_hi)


def _kamal_jt_flat(x: float, y: float, q1: float, q2: float,
                   q3: float) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
    # lengths_from_actuators inlined (same arithmetic) for the 1 kHz path
    l5 = 0.5 * q3
    s = q1 + q2
    disc = s * s - 2.0 * (4.0 * l5 * l5 - q1 * q1 - q2 * q2)
    if not disc >= 0.0:
        lengths_from_actuators(q1, q2, q3)  # raises with the full message
    l1 = 0.5 * (-s + math.sqrt(disc))
    l3 = 0.5 * (q1 - l1)
    l7 = 0.5 * (q2 - l1)
    if not (l1 > 0.0 and l3 > 0.0 and l5 > 0.0 and l7 > 0.0):
        lengths_from_actuators(q1, q2, q3)
    i1 = 1.0 / l1
    f = 2.0 / l3
    e = 2.0 / l5
    a = i1 + f
    b = i1 + 2.0 / l7
    return ((-x * a, -x * b, -x * e, -y * a, -y * b, -y * e),
            ((f, 0.0, e, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, a, i1, 0.0)))


def _kamal_ym_flat(x: float, y: float, xd0: float, xd1: float, xdd0: float,
                   xdd1: float) -> tuple[tuple[float], tuple[float]]:
    return (xdd0,), (xdd1 + G0,)



