"""The ARAS-Diamond built in MuJoCo: its closed chain by an equality constraint.

The spherical five-bar of :mod:`control.robots.diamond` as a MuJoCo model, for
``plant.engine: mujoco``:

* two open chains from the base: link 1 (hinge about the base axis a = z, angle θ2)
  carrying link 3 (hinge about b), and link 2 (hinge about z, angle θ1) carrying link 4
  (hinge about c); every axis passes through the remote centre of motion (the origin);
* the loop is closed by one ``connect`` equality constraint: the point at 1 m along the
  end-effector axis d of link 3 coincides with link 4's. Because both links already
  turn about the origin, sharing that point leaves them only the relative rotation about
  d — the revolute joint on the end-effector axis (one of the constraint's three rows is
  redundant, which MuJoCo's regularised solver takes);
* each link's body frame is the link frame of the model (R = [unit((p×q)×p), unit(p×q),
  p]), its inertia the plant's true 36 parameters: first moment h_i = m_i ρ_i and inertia
  about the RCM I_Ai, entered as a mass m_i (the published one: a body turning about a
  fixed point moves with h_i and I_Ai alone, so any positive mass gives the same motion)
  at ρ_i = h_i/m_i with the centroidal inertia I_Ai − (|h_i|² E − h_i h_iᵀ)/m_i;
* a motor per actuated hinge (τ1 on θ1, τ2 on θ2, N·m), clipped to the rating;
* gravity the robot's (base frame, default [0, −9.81, 0]).

MuJoCo's equality constraints are soft: the constraint force is a stiff, critically
damped spring on the violation (``solref`` time constant :data:`EQ_TIMECONST_S`,
``solimp`` impedance :data:`EQ_SOLIMP`); the closure error this leaves is measured in
the tests and reported in the docs. The task-space viscous friction F_v ẋ of the
paper's model (Table II) has no MuJoCo joint counterpart (it acts on φ, γ, not on a
hinge); it is applied as the joint torques (Jᵀ)⁻¹(−F_v ẋ) at every step, with Jᵀ of
the robot model's kinematics (:meth:`~control.robots.diamond.ArasDiamond.jt_terms`) at
the MuJoCo state and ẋ the rate at mid-step extrapolated
from the last two steps (so the held torque is second-order accurate in the step, as
the rest of the integration; held at the step's start it was first order: 55 µrad
apart from the project's plant after 0.3 s against 1 nrad without friction).

Task coordinates are read back from MuJoCo's link orientations: d = R₃ (sin β, 0, cos β),
φ = atan2(d_y, d_x), γ = arccos d_z; the joint angles from the hinges.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector
from sim_backend.mujoco_plant import _f, import_mujoco
from sim_backend.plant import Plant as _OwnPlant
from sim_backend.plant import period_substeps

#: time constant of the loop-closure constraint, s (MuJoCo's solref[0]; at least twice the
#: step MuJoCo recommends — it is raised to 2 substeps when the step is coarser)
EQ_TIMECONST_S = 2e-3
#: impedance of the loop-closure constraint (MuJoCo's solimp: d0, d_width, width)
EQ_SOLIMP = (0.9999, 0.9999, 0.001)


def _u(theta: float, alpha: float) -> np.ndarray:
    return np.array([math.sin(alpha) * math.cos(theta), math.sin(alpha) * math.sin(theta),
                     math.cos(alpha)])


def _link_frame(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    n = np.cross(p, q)
    e2 = n / np.linalg.norm(n)
    return np.column_stack((np.cross(e2, p), e2, p))


def _quat(mj: Any, rot: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mj.mju_mat2Quat(out, np.ascontiguousarray(rot).reshape(-1))
    return out


def diamond_xml(robot: Any, params: ParameterSet, x0: Vector, timestep_s: float,
                drive_attrs: dict[str, Any] | None = None,
                lag_s: float = 0.0) -> tuple[str, tuple[float, float]]:
    """The MJCF text of the ARAS-Diamond assembled at pose ``x0`` = [φ, γ], and the joint
    angles (θ1, θ2) there (the hinges' zero).

    Args:
        drive_attrs: extra attributes of the two actuated hinges (the drive train's
            ``frictionloss``, ``damping``); default none.
        lag_s: the motors' first-order lag time constant, s (0: plain motors).
    """
    from control.robots.diamond import _MASS_KG, BETA_RAD, N_RIGID, _alpha_of

    mj = import_mujoco()
    alpha = _alpha_of(params)
    phi, gamma = (float(v) for v in x0)
    th1, th2 = (float(v) for v in robot.actuator_positions(np.array([phi, gamma]), params))
    b, c = _u(th2, alpha), _u(th1, alpha)
    d = np.array([math.sin(gamma) * math.cos(phi), math.sin(gamma) * math.sin(phi), math.cos(gamma)])
    z = np.array([0.0, 0.0, 1.0])
    r1, r2 = _link_frame(z, b), _link_frame(z, c)
    r3, r4 = _link_frame(b, d), _link_frame(c, d)
    theta = np.asarray(params.dyn, dtype=float)[:N_RIGID]

    def inertial(i: int) -> str:
        h = theta[9 * i:9 * i + 3]
        ixx, ixy, ixz, iyy, iyz, izz = theta[9 * i + 3:9 * i + 9]
        mass = _MASS_KG[i]
        ic = (np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
              - (float(h @ h) * np.eye(3) - np.outer(h, h)) / mass)
        return (f'<inertial pos="{_f(h / mass)}" mass="{mass!r}" fullinertia="'
                f'{_f([ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]])}"/>')

    tc = max(EQ_TIMECONST_S, 2.0 * timestep_s)
    da = "".join(f' {k}="{v if isinstance(v, str) else repr(v)}"'
                 for k, v in (drive_attrs or {}).items())
    if lag_s > 0:
        motors = "".join(f'<general name="{n}" joint="{j}" gear="1" dyntype="filter" '
                         f'dynprm="{lag_s!r}" gainprm="1" biastype="none"/>'
                         for n, j in (("tau1", "j2"), ("tau2", "j1")))
    else:
        motors = '<motor name="tau1" joint="j2" gear="1"/><motor name="tau2" joint="j1" gear="1"/>'
    anchor = (math.sin(BETA_RAD), 0.0, math.cos(BETA_RAD))  # d in link 3's frame, 1 m out
    g = np.asarray(robot.gravity, dtype=float)
    xml = (
        '<mujoco model="aras_diamond">'
        f'<option timestep="{timestep_s!r}" integrator="RK4" gravity="{_f(g)}">'
        '<flag contact="disable"/></option>'
        '<worldbody>'
        f'<body name="link1" quat="{_f(_quat(mj, r1))}">{inertial(0)}'
        f'<joint name="j1" type="hinge" axis="0 0 1"{da}/>'
        f'<body name="link3" quat="{_f(_quat(mj, r1.T @ r3))}">{inertial(2)}'
        '<joint name="j3" type="hinge" axis="0 0 1"/></body></body>'
        f'<body name="link2" quat="{_f(_quat(mj, r2))}">{inertial(1)}'
        f'<joint name="j2" type="hinge" axis="0 0 1"{da}/>'
        f'<body name="link4" quat="{_f(_quat(mj, r2.T @ r4))}">{inertial(3)}'
        '<joint name="j4" type="hinge" axis="0 0 1"/></body></body>'
        '</worldbody>'
        f'<equality><connect body1="link3" body2="link4" anchor="{_f(anchor)}" '
        f'solref="{tc!r} 1" solimp="{_f(EQ_SOLIMP)}"/></equality>'
        f'<actuator>{motors}</actuator></mujoco>')
    return xml, (th1, th2)


class MujocoDiamondPlant:
    """The ARAS-Diamond's plant integrated by MuJoCo (the interface of
    :class:`sim_backend.plant.Plant`).

    Args:
        robot: an :class:`control.robots.diamond.ArasDiamond`.
        params: the true parameters (α from θ_k, the 36 rigid-body parameters, F_v).
        x0: initial pose [φ, γ], rad; the model is assembled there.
        xdot0: initial rate; only rest (zeros) is supported.
        substep_s: MuJoCo's step, s.
        effects: the plant effects (:class:`sim_backend.effects.PlantEffects`): the drive
            train's Coulomb and viscous friction as the actuated hinges' ``frictionloss``
            and ``damping`` (N·m, N·m·s/rad), the torque loop's lag as ``filter``
            actuators, the quantisation input-side
            (:func:`sim_backend.effects.quantise_efforts`); the others are refused
            (:func:`sim_backend.mujoco_plant.unmodelled_effects`).
        initial_efforts: the torques the lag starts at; None: zero.

    Raises:
        ImportError: MuJoCo missing (the message says how to install it).
        ValueError: a non-zero xdot0, a pose outside the workspace, a bad substep.
    """

    method = "mujoco-rk4"

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Vector,
                 xdot0: Vector | None = None, substep_s: float = 5e-4, effects: Any = None,
                 initial_efforts: Vector | None = None) -> None:
        if not (substep_s > 0):
            raise ValueError(f"plant substep_s={substep_s!r} must be > 0 s")
        if xdot0 is not None and any(float(v) != 0.0 for v in xdot0):
            raise ValueError("the MuJoCo ARAS-Diamond starts at rest: xdot0 must be zeros")
        from sim_backend.mujoco_plant import refuse_unmodelled

        eff = effects if effects is not None and getattr(effects, "any", False) else None
        refuse_unmodelled(robot, eff)
        mj = import_mujoco()
        from control.robots.diamond import BETA_RAD

        self._mj = mj
        self.robot = robot
        self.params = params
        self.n = 2
        self.substep_s = substep_s
        self.effects = eff
        drive: dict[str, Any] = {}
        lag_s = 0.0
        if eff is not None:
            from sim_backend.mujoco_plant import friction_attrs

            drive = friction_attrs(eff.drive_coulomb, eff.drive_viscous, substep_s)
            if eff.torque_bandwidth_hz > 0:
                lag_s = 1.0 / (2.0 * math.pi * eff.torque_bandwidth_hz)
        self._lag = lag_s > 0
        self.xml, (self._th1_0, self._th2_0) = diamond_xml(robot, params, x0, substep_s,
                                                           drive, lag_s)
        try:
            self.model = mj.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ValueError(
                f"MuJoCo refuses this ARAS-Diamond: {str(exc).splitlines()[0]} (a link's "
                "parameters — first moment and inertia about the centre of motion, moved to "
                "its centre of mass — that no rigid body has; an as-built draw moves each "
                "lumped parameter on its own: run MuJoCo on the published set with "
                "as_built.mode=none, or use plant.engine=paradapt)") from None
        self.data = mj.MjData(self.model)
        mj.mj_forward(self.model, self.data)
        self._link3 = self.model.body("link3").id
        self._link4 = self.model.body("link4").id
        self._d_local = np.array([math.sin(BETA_RAD), 0.0, math.cos(BETA_RAD)])
        self._sb, self._cb = math.sin(BETA_RAD), math.cos(BETA_RAD)
        self._fv = tuple(float(v) for v in np.asarray(params.dyn, dtype=float)[36:38])
        self._cot_alpha = float(params.kin[0])
        self._lo = tuple(float(v) for v in robot.effort_min)
        self._hi = tuple(float(v) for v in robot.effort_max)
        self._u = (0.0, 0.0)
        if eff is not None and initial_efforts is not None:
            self._u = tuple(float(min(max(v, lo), hi)) for v, lo, hi in  # type: ignore[assignment]
                            zip(initial_efforts, self._lo, self._hi, strict=True))
        self.data.ctrl[:] = self._u
        if self._lag:
            self.data.act[:] = self._u
        self.t = 0.0
        self._steps_for: tuple[float, int, float] = (math.nan, 1, 0.0)
        m_ = robot.m
        self._brake_cmd = [False] * m_
        self._brake_left = [math.inf] * m_
        self.locked: list[float | None] = [None] * m_
        self._frozen = False
        self._phi_last = float(x0[0])
        #: the rate at the previous step's start (the friction's extrapolation), or None
        self._v_last: tuple[float, float] | None = None
        self._read_state()

    def _read_state(self) -> None:
        d = self.data
        r = d.xmat[self._link3].tolist()  # link 3's frame, row-major
        sb, cb = self._sb, self._cb  # d = R₃ (sin β, 0, cos β)
        dx, dy, dz = r[0] * sb + r[2] * cb, r[3] * sb + r[5] * cb, r[6] * sb + r[8] * cb
        phi = math.atan2(dy, dx)
        phi += 2.0 * math.pi * round((self._phi_last - phi) / (2.0 * math.pi))  # continuous
        gamma = math.acos(max(-1.0, min(1.0, dz)))
        # the axis' rate from link 3's angular velocity ω = z q̇1 + b q̇3 (link 1's turn
        # about z plus link 3's own about b, its frame's third column)
        qv = d.qvel.tolist()
        q1v, q3v = qv[0], qv[1]
        wx, wy, wz = r[2] * q3v, r[5] * q3v, q1v + r[8] * q3v
        ddx, ddy, ddz = wy * dz - wz * dy, wz * dx - wx * dz, wx * dy - wy * dx
        rho2 = dx * dx + dy * dy
        self.x = (phi, gamma)
        self.xdot = ((dx * ddy - dy * ddx) / rho2, -ddz / math.sqrt(rho2))
        self._phi_last = phi

    def _joint_angles(self) -> tuple[float, float]:
        qpos = self.data.qpos  # j1 (θ2), j3, j2 (θ1), j4 in tree order
        return self._th1_0 + float(qpos[2]), self._th2_0 + float(qpos[0])

    def closure_error_m(self) -> float:
        """Distance between link 3's and link 4's points 1 m out on the end-effector
        axis, m (= rad of axis misalignment): what the soft constraint leaves."""
        d = self.data
        a3 = d.xmat[self._link3].reshape(3, 3) @ self._d_local
        a4 = d.xmat[self._link4].reshape(3, 3) @ self._d_local
        return float(np.linalg.norm(a3 - a4))

    # PlantPort -------------------------------------------------------------------------
    def set_efforts(self, efforts: Vector) -> None:
        """Apply joint torques [τ1, τ2] (held until the next call), clipped to the rating."""
        if len(efforts) != 2:
            raise ValueError(f"{len(efforts)} efforts for 2 actuators")
        self._u = tuple([lo if not v >= lo else hi if v > hi else float(v)  # type: ignore[assignment]
                         for v, lo, hi in zip(efforts, self._lo, self._hi, strict=True)])
        if self.effects is not None and self.effects.torque_step > 0:
            from sim_backend.effects import quantise_efforts

            self._u = tuple(float(v) for v in quantise_efforts(  # type: ignore[assignment]
                self._u, self.effects.torque_step, self._lo, self._hi))
        self.data.ctrl[:] = self._u

    def schedule_wrench(self, t_s: float, wrench: Vector) -> None:
        """Not offered: the ARAS-Diamond's plant takes no external wrench (as the
        project's own plant, whose ``forward_dynamics`` has none for this robot)."""
        raise ValueError("the ARAS-Diamond's plant takes no external wrench")

    def _friction(self) -> None:
        """The task-space viscous friction −F_v ẋ as hinge torques τ with Jᵀ τ = −F_v ẋ,
        Jᵀ = [[1, 1], [e, −e]], e = cos Â cot γ / sin Â − cot α / sin Â (the model's
        :meth:`~control.robots.diamond.ArasDiamond.jt_terms`, Â = (θ1 − θ2)/2 from the
        hinges)."""
        fv0, fv1 = self._fv
        if fv0 == 0.0 and fv1 == 0.0:
            return
        self._mj.mj_kinematics(self.model, self.data)
        self._read_state()
        th1, th2 = self._joint_angles()
        a_hat = 0.5 * (th1 - th2)
        s_a = math.sin(a_hat)
        gamma = self.x[1]
        e = (math.cos(a_hat) * math.cos(gamma) / math.sin(gamma) - self._cot_alpha) / s_a
        v0, v1 = self.xdot
        last = self._v_last
        self._v_last = (v0, v1)
        if last is not None:  # the rate at mid-step, extrapolated from the last step's change
            v0, v1 = 1.5 * v0 - 0.5 * last[0], 1.5 * v1 - 0.5 * last[1]
        f0, f1 = -fv0 * v0, -fv1 * v1
        qf = self.data.qfrc_applied
        qf[2] = 0.5 * (f0 + f1 / e)  # τ1 on θ1 (joint j2)
        qf[0] = 0.5 * (f0 - f1 / e)  # τ2 on θ2 (joint j1)

    # brakes --------------------------------------------------------------------------
    #: the own plant's brake bookkeeping (``_brake_cmd``, ``_brake_left``, ``locked``,
    #: ``_frozen``): a brake commanded closed holds :data:`sim_backend.plant.BRAKE_CLOSE_S`
    #: later. Once every joint's brake holds, the mechanism rests where it is; a partly
    #: braked Diamond is not modelled (its joints turn freely until both brakes hold, which
    #: the stop commands together).
    command_brakes = _OwnPlant.command_brakes
    brakes_closed = _OwnPlant.brakes_closed

    def _count_brakes(self, dt_s: float) -> None:
        for i in range(len(self.locked)):
            if self._brake_cmd[i] and self.locked[i] is None:
                self._brake_left[i] -= dt_s
                if self._brake_left[i] <= 1e-12:
                    self.locked[i] = float(self._joint_angles()[i])
        if all(v is not None for v in self.locked):
            self.data.qvel[:] = 0.0
            self._frozen = True

    def advance(self, dt_s: float) -> None:
        """Integrate over dt_s with the held torques (the friction updated every step)."""
        if any(self._brake_cmd):
            self._count_brakes(dt_s)
        if self._frozen:
            self.t += dt_s
            return
        if dt_s != self._steps_for[0]:
            self._steps_for = period_substeps(dt_s, self.substep_s)
            self.model.opt.timestep = self._steps_for[2]
        _, steps, h = self._steps_for
        mj, m, d = self._mj, self.model, self.data
        for _ in range(steps):
            self._friction()
            mj.mj_step(m, d)
        if not math.isfinite(float(d.qpos.sum() + d.qvel.sum())):
            raise ValueError(f"MuJoCo ARAS-Diamond: the state became non-finite at t = "
                             f"{self.t:.4f} s (last pose {self.x})")
        mj.mj_kinematics(m, d)  # the link frames at the new state
        self._read_state()
        self.t += dt_s

    def actuator_positions(self) -> np.ndarray:
        """Joint angles [θ1, θ2], rad (MuJoCo's hinges)."""
        return np.asarray(self._joint_angles())

    def actuator_tuple(self) -> tuple[float, ...]:
        """:meth:`actuator_positions` as a tuple of floats."""
        return self._joint_angles()

    @property
    def efforts(self) -> tuple[float, ...]:
        """The torques the motors apply now (after clipping and quantisation; with a torque
        lag its state, MuJoCo's actuator activation)."""
        if self._lag:
            return tuple(self.data.act.tolist())
        return self._u
