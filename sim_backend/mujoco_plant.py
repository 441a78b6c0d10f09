"""The simulated plant built in MuJoCo: an independent check of :mod:`sim_backend.plant`.

The project's own plant integrates the robot model's ``forward_dynamics`` — the same
equations the controller's regressors are derived from. This plant builds the robot's
geometry and inertia as a MuJoCo model and lets MuJoCo's own multibody dynamics, tendon
kinematics and integrator move it, so a slip shared by the model and the control law
(a sign, a Jacobian column, a gravity term) shows up as a disagreement between the two
plants. It is selected with the scenario key ``plant.engine: mujoco``.

The MuJoCo model of a cable robot (the Kamal-ol-molk and any described robot):

* the platform is one body: two slide joints (``xy``), two slides and a hinge about z
  (``xyth``, the planar robots live in the world's x-y plane), or a free joint (``xyz``);
  its mass, centre of mass and inertia are the plant's *true* dynamic parameters;
* every cable is a branch of a **spatial tendon** from a site at its base anchor (the
  true anchors) to a site at its platform attachment; the cables an actuator winds in
  series are branches of one tendon (``pulley`` elements, divisor 1), so the tendon's
  length is the actuator position q_j = Σ l_i that the encoder reads;
* one **motor actuator per winch** on its tendon, gear −1: the control is the cable
  tension in N, pulling the platform towards the anchors; the tensions are clipped to
  the drive's [min, max] before they act, as in the project's plant;
* gravity is the robot's (the Kamal-ol-molk's task plane is vertical: g = (0, −9.81, 0)
  in its x-y frame, the same convention as :mod:`control.robots.kamal`);
* contacts are off (the model has no geometry that could touch) and there are no
  joint limits, damping or armature: the rigid, massless-cable limit the project's
  plant integrates.

Integrator: MuJoCo's classical RK4 at the scenario's ``plant_substep_s`` (the period
split into equal steps, as the project's plant does), the tensions held over the period.
Elastic cables (tendon stiffness and damping) and winch inertia (a hinge per drum
coupled to its tendon) are MuJoCo features this builder leaves room for:
:func:`cable_robot_xml` takes per-tendon attributes.

The ARAS-Diamond (a spherical five-bar) is built by :mod:`sim_backend.mujoco_diamond`
with its loop closed by an equality constraint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector
from sim_backend.plant import Plant as _OwnPlant

#: the install hint shown when MuJoCo is missing
INSTALL_HINT = "pip install 'paradapt[mujoco]' (or pip install mujoco)"


def import_mujoco() -> Any:
    """The ``mujoco`` module, or an ImportError that says how to install it."""
    try:
        import mujoco
    except ImportError as exc:
        raise ImportError(f"plant.engine: mujoco needs the MuJoCo Python package: "
                          f"{INSTALL_HINT} ({exc})") from None
    return mujoco


@dataclass(frozen=True)
class CableLayout:
    """A cable robot's geometry and inertia as the MuJoCo builder needs them (SI).

    Attributes:
        kind: ``xy`` | ``xyth`` | ``xyz`` (see :mod:`control.robots.described`).
        anchors: base anchor of every cable, world frame, (mc, 3) m.
        attachments: platform attachment of every cable, platform frame, (mc, 3) m.
        actuator: the actuator index that winds each cable, (mc,).
        m: actuator count.
        mass_kg, com_m: platform mass and centre of mass (platform frame).
        inertia_com: 3×3 inertia about the centre of mass, platform frame, kg·m².
        gravity: world gravity, m/s² (3 entries).
        home_rotation: R₀, the platform's home orientation (``xyz``), 3×3.
    """

    kind: str
    anchors: np.ndarray
    attachments: np.ndarray
    actuator: np.ndarray
    m: int
    mass_kg: float
    com_m: np.ndarray
    inertia_com: np.ndarray
    gravity: np.ndarray
    home_rotation: np.ndarray


def _pad3(v: Sequence[float]) -> np.ndarray:
    out = np.zeros(3)
    out[:len(v)] = np.asarray(v, dtype=float)
    return out


def cable_layout(robot: RobotModel, params: ParameterSet) -> CableLayout:
    """The :class:`CableLayout` of a cable robot with parameters ``params`` (the plant's).

    The Kamal-ol-molk (a point mass, n = 2) is a cable list of its own: actuator 1 winds
    cables 1, 3, 4 (anchors (0, d), (c, d), (c, d)), actuator 2 cables 2, 7, 8 ((0, d),
    (0, 0), (0, 0)), actuator 3 cables 5, 6 ((c, 0), (c, 0)); the parallelograms' cables
    attach at the point mass. A described robot gives its anchors for ``params.kin``.

    Raises:
        ValueError: the robot is not a cable robot this builder knows.
    """
    if getattr(robot, "actuator_kind", "") != "cable":
        raise ValueError(f"robot {robot.name!r} is not a cable robot; the MuJoCo cable builder "
                         "takes the Kamal-ol-molk and described cable robots")
    if robot.name == "kamal" and not hasattr(robot, "desc"):
        c, d = (float(v) for v in params.kin)
        anchors = np.array([[0, d, 0], [c, d, 0], [c, d, 0],  # actuator 1: cables 1, 3, 4
                            [0, d, 0], [0, 0, 0], [0, 0, 0],  # actuator 2: cables 2, 7, 8
                            [c, 0, 0], [c, 0, 0]], dtype=float)  # actuator 3: cables 5, 6
        mass = float(params.dyn[0])
        from control.robots.kamal import G0

        return CableLayout("xy", anchors, np.zeros((8, 3)), np.array([0, 0, 0, 1, 1, 1, 2, 2]),
                           3, mass, np.zeros(3), np.zeros((3, 3)), np.array([0.0, -G0, 0.0]),
                           np.eye(3))
    desc = getattr(robot, "desc", None)
    if desc is None:
        raise ValueError(f"robot {robot.name!r}: no cable description the MuJoCo builder can read")
    kind = desc.kind
    anchors = np.array([_pad3(a) for a in robot.anchors(params.kin)])  # type: ignore[attr-defined]
    attach = np.array([_pad3(c.attachment) for c in desc.cables])
    act = np.array([c.actuator for c in desc.cables], dtype=int)
    dyn = np.asarray(params.dyn, dtype=float)
    mass = float(dyn[0])
    if kind == "xy":
        com = np.zeros(3)
        inertia = np.zeros((3, 3))
    elif kind == "xyth":
        com = _pad3(dyn[1:3] / mass)
        izz = float(dyn[3]) - mass * float(com @ com)  # θ_m holds Izz about p
        inertia = np.diag([izz, izz, izz])  # only Izz acts (one hinge about z)
    else:
        com = dyn[1:4] / mass
        ixx, iyy, izz, ixy, ixz, iyz = dyn[4:10]
        ip = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        inertia = ip - mass * (float(com @ com) * np.eye(3) - np.outer(com, com))
    from control.robots.described import expm_so3

    r0 = expm_so3(np.asarray(desc.home_rotation, dtype=float)) if kind == "xyz" else np.eye(3)
    return CableLayout(kind, anchors, attach, act, robot.m, mass, com, inertia,
                       _pad3(desc.gravity_m_s2), r0)


def _f(v: Sequence[float] | np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in v)


def cable_robot_xml(lay: CableLayout, timestep_s: float,
                    tendon_attrs: Sequence[dict[str, float]] | None = None) -> str:
    """The MJCF text of a cable robot (see the module docstring for what it holds).

    Args:
        lay: the geometry and inertia.
        timestep_s: MuJoCo's integration step, s.
        tendon_attrs: per actuator, extra ``<spatial>`` attributes (e.g. ``stiffness``,
            ``damping``, ``springlength`` for elastic cables); default none (rigid).
    """
    if lay.kind == "xy":
        # a point mass: only the mass acts (slide joints); a tiny inertia keeps the
        # compiler's positive-definite check
        inertial = f'<inertial pos="0 0 0" mass="{lay.mass_kg!r}" diaginertia="1e-9 1e-9 1e-9"/>'
    else:
        i = lay.inertia_com
        inertial = (f'<inertial pos="{_f(lay.com_m)}" mass="{lay.mass_kg!r}" fullinertia="'
                    f'{_f([i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])}"/>')
    if lay.kind == "xyz":
        joints = '<freejoint name="platform"/>'
    else:
        joints = ('<joint name="x" type="slide" axis="1 0 0"/>'
                  '<joint name="y" type="slide" axis="0 1 0"/>')
        if lay.kind == "xyth":
            joints += '<joint name="th" type="hinge" axis="0 0 1"/>'
    anchor_sites = "".join(f'<site name="a{i}" pos="{_f(a)}"/>' for i, a in enumerate(lay.anchors))
    attach_sites = "".join(f'<site name="b{i}" pos="{_f(b)}"/>'
                           for i, b in enumerate(lay.attachments))
    tendons = []
    for j in range(lay.m):
        cables = [i for i in range(len(lay.actuator)) if lay.actuator[i] == j]
        if not cables:
            raise ValueError(f"actuator {j} winds no cable")
        extra = (tendon_attrs or [{}] * lay.m)[j]
        attrs = "".join(f' {k}="{v!r}"' for k, v in extra.items())
        path = '<pulley divisor="1"/>'.join(f'<site site="a{i}"/><site site="b{i}"/>'
                                            for i in cables)
        tendons.append(f'<spatial name="t{j}"{attrs}>{path}</spatial>')
    motors = "".join(f'<motor name="u{j}" tendon="t{j}" gear="-1"/>' for j in range(lay.m))
    return (
        '<mujoco model="cable_robot">'
        f'<option timestep="{timestep_s!r}" integrator="RK4" gravity="{_f(lay.gravity)}">'
        '<flag contact="disable"/></option>'
        f'<worldbody>{anchor_sites}<body name="platform">{inertial}{joints}{attach_sites}'
        '</body></worldbody>'
        f'<tendon>{"".join(tendons)}</tendon><actuator>{motors}</actuator></mujoco>')


class MujocoPlant:
    """A cable robot's plant integrated by MuJoCo, behind the project plant's interface
    (the ``PlantPort`` of :class:`sim_backend.plant.Plant`: ``set_efforts``, ``advance``,
    ``x``, ``xdot``, ``actuator_positions``/``actuator_tuple``, ``efforts``,
    ``schedule_wrench``).

    Args:
        robot: the model (a cable robot: Kamal-ol-molk or described).
        params: the true parameters (geometry and inertia of the MuJoCo model).
        x0, xdot0: initial task position and velocity (the robot's task coordinates).
        substep_s: MuJoCo's step, s (a period is split into ceil(period/substep_s) steps).

    Raises:
        ImportError: MuJoCo is not installed (the message says how to install it).
        ValueError: a bad substep or a robot the builder does not take.
    """

    method = "mujoco-rk4"

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Vector,
                 xdot0: Vector | None = None, substep_s: float = 5e-4) -> None:
        if not (substep_s > 0):
            raise ValueError(f"plant substep_s={substep_s!r} must be > 0 s")
        mj = import_mujoco()
        self._mj = mj
        self.robot = robot
        self.params = params
        self.n = robot.n
        self.substep_s = substep_s
        self.layout = cable_layout(robot, params)
        self.xml = cable_robot_xml(self.layout, substep_s)
        try:
            self.model = mj.MjModel.from_xml_string(self.xml)
        except ValueError as exc:
            raise ValueError(f"MuJoCo refuses the model of robot {robot.name!r}: "
                             f"{str(exc).splitlines()[0]} (a platform inertia that no rigid body "
                             "has — principal moments with A + B < C — cannot be simulated "
                             "there)") from None
        self.data = mj.MjData(self.model)
        self.t = 0.0
        self._lo = tuple(float(v) for v in robot.effort_min)
        self._hi = tuple(float(v) for v in robot.effort_max)
        self._u = tuple(0.0 for _ in range(robot.m))
        self._steps_for: tuple[float, int, float] = (math.nan, 1, 0.0)
        self._wext_at: tuple[float, np.ndarray] | None = None
        self._wext: np.ndarray | None = None
        self._xyz = self.layout.kind == "xyz"
        m = robot.m
        #: holding brakes, as the own plant's (sim_backend.plant): per drum commanded
        #: closed, time left until it holds (s), the locked actuator length (m) or None
        self._brake_cmd = [False] * m
        self._brake_left = [math.inf] * m
        self.locked: list[float | None] = [None] * m
        self._frozen = False
        self._set_state(np.asarray(x0, dtype=float),
                        np.zeros(self.n) if xdot0 is None else np.asarray(xdot0, dtype=float))

    # state conversion ----------------------------------------------------------------
    def _set_state(self, x: np.ndarray, xdot: np.ndarray) -> None:
        mj, d = self._mj, self.data
        if not self._xyz:
            d.qpos[:] = x
            d.qvel[:] = xdot
        else:
            from control.robots.described import expm_so3, left_jacobian

            rot = expm_so3(x[3:6]) @ self.layout.home_rotation
            quat = np.empty(4)
            mj.mju_mat2Quat(quat, rot.reshape(-1))
            d.qpos[:3] = x[:3]
            d.qpos[3:7] = quat
            omega_world = left_jacobian(x[3:6]) @ xdot[3:6]
            d.qvel[:3] = xdot[:3]
            d.qvel[3:6] = rot.T @ omega_world  # a free joint's angular velocity is local
        mj.mj_forward(self.model, d)
        self._read_state()

    def _read_state(self) -> None:
        d = self.data
        if not self._xyz:
            self.x = tuple(d.qpos.tolist())
            self.xdot = tuple(d.qvel.tolist())
        else:
            phi, rot = self._rotation_vector()
            from control.robots.described import left_jacobian

            omega_world = rot @ d.qvel[3:6]
            phidot = np.linalg.solve(left_jacobian(phi), omega_world)
            self.x = (*(float(v) for v in d.qpos[:3]), *(float(v) for v in phi))
            self.xdot = (*(float(v) for v in d.qvel[:3]), *(float(v) for v in phidot))
        self._q: tuple[float, ...] | None = None

    def _rotation_vector(self) -> tuple[np.ndarray, np.ndarray]:
        """(φ, R) with R = exp([φ]×) R₀ the platform's orientation, |φ| ≤ π."""
        mj = self._mj
        quat = np.asarray(self.data.qpos[3:7], dtype=float)
        rot = np.empty(9)
        mj.mju_quat2Mat(rot, quat)
        rot3 = rot.reshape(3, 3)
        q0 = np.empty(4)
        mj.mju_mat2Quat(q0, self.layout.home_rotation.reshape(-1))
        q0c = np.empty(4)
        mj.mju_negQuat(q0c, q0)
        rel = np.empty(4)
        mj.mju_mulQuat(rel, quat, q0c)  # R R₀ᵀ
        phi = np.empty(3)
        mj.mju_quat2Vel(phi, rel, 1.0)  # the rotation vector (angle ≤ π)
        return phi, rot3

    # PlantPort -------------------------------------------------------------------------
    def set_efforts(self, efforts: Vector) -> None:
        """Apply actuator efforts (held until the next call), clipped to the ratings."""
        if len(efforts) != len(self._lo):
            raise ValueError(f"{len(efforts)} efforts for {len(self._lo)} actuators")
        self._u = tuple([lo if not v >= lo else hi if v > hi else float(v)
                         for v, lo, hi in zip(efforts, self._lo, self._hi, strict=True)])
        self.data.ctrl[:] = self._u

    def schedule_wrench(self, t_s: float, wrench: Vector) -> None:
        """Apply the external generalised force ``wrench`` (N, N·m on the task
        coordinates) from plant time t_s on. Planar robots: exact (the joints are the task
        coordinates). Spatial robots: the torque part is mapped to the body once a
        control period (τ = T(φ)⁻ᵀ w), held over the period."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (self.n,):
            raise ValueError(f"wrench has {w.size} entries; expected {self.n}")
        self._wext_at = (float(t_s), w)

    def _apply_wrench(self) -> None:
        w = self._wext
        if w is None:
            return
        if not self._xyz:
            self.data.qfrc_applied[:] = w
            return
        from control.robots.described import left_jacobian

        phi, rot = self._rotation_vector()
        tau_world = np.linalg.solve(left_jacobian(phi).T, w[3:6])
        self.data.qfrc_applied[:3] = w[:3]
        self.data.qfrc_applied[3:6] = rot.T @ tau_world

    # brakes --------------------------------------------------------------------------
    #: the own plant's brake bookkeeping, on the same attributes (``_brake_cmd``,
    #: ``_brake_left``, ``locked``, ``_frozen``): a brake commanded closed holds
    #: :data:`sim_backend.plant.BRAKE_CLOSE_S` later, a released one opens at once. A locked
    #: drum's cable is then a stiff, critically damped spring that only pulls
    #: (:data:`sim_backend.plant.BRAKED_CABLE_STIFFNESS_N_PER_M`), applied through its
    #: winch's actuator at every MuJoCo step; with every drum locked the platform rests
    #: where it is (rigid cables fix it), as on the own plant.
    command_brakes = _OwnPlant.command_brakes
    brakes_closed = _OwnPlant.brakes_closed

    def _advance_braked(self, steps: int, h: float) -> None:
        """``steps`` MuJoCo steps of ``h`` while a brake closes or holds."""
        from sim_backend.plant import BRAKED_CABLE_STIFFNESS_N_PER_M as k_lock

        mj, model, d = self._mj, self.model, self.data
        mass = float(np.max(np.diag(np.atleast_2d(self._mass_matrix()))))
        c_lock = 2.0 * math.sqrt(k_lock * mass / max(1, len(self.locked)))
        # the stiff cable's step: explicit stepping of k/m needs h well below 2/ω
        sub = max(1, math.ceil(h / (0.2 / math.sqrt(k_lock / max(mass, 1e-9)))))
        model.opt.timestep = h / sub
        for _ in range(steps * sub):
            for i in range(len(self.locked)):
                if self._brake_cmd[i] and self.locked[i] is None:
                    self._brake_left[i] -= h / sub
                    if self._brake_left[i] <= 1e-12:
                        mj.mj_fwdPosition(model, d)
                        self.locked[i] = float(d.ten_length[i])
            if all(v is not None for v in self.locked):
                d.qvel[:] = 0.0  # every drum locked: the platform at rest where it is
                self._frozen = True
                break
            ctrl = list(self._u)
            if any(v is not None for v in self.locked):
                mj.mj_fwdPosition(model, d)
                mj.mj_fwdVelocity(model, d)
                for i, lk in enumerate(self.locked):
                    if lk is not None:
                        pull = k_lock * (float(d.ten_length[i]) - lk) + c_lock * float(d.ten_velocity[i])
                        ctrl[i] = min(max(pull, 0.0), 1e9)
            d.ctrl[:] = ctrl
            mj.mj_step(model, d, 1)
        d.ctrl[:] = self._u
        model.opt.timestep = h

    def _mass_matrix(self) -> np.ndarray:
        mm = getattr(self.robot, "mass_matrix", None)
        if mm is None:
            return np.ones(1)
        return np.asarray(mm(np.asarray(self.x), self.params.dyn), dtype=float)

    def advance(self, dt_s: float) -> None:
        """Integrate over dt_s with the held efforts."""
        pending = self._wext_at
        if pending is not None and self.t >= pending[0] - 1e-12:
            self._wext = pending[1]
            self._wext_at = None
        if dt_s == self._steps_for[0]:
            _, steps, h = self._steps_for
        else:
            steps = max(1, math.ceil(dt_s / self.substep_s - 1e-9))
            h = dt_s / steps
            self._steps_for = (dt_s, steps, h)
            self.model.opt.timestep = h
        self._apply_wrench()
        if self._frozen:
            self.t += dt_s
            return
        if any(self._brake_cmd):
            self._advance_braked(steps, h)
        else:
            self._mj.mj_step(self.model, self.data, steps)
        d = self.data
        if not math.isfinite(float(d.qpos.sum() + d.qvel.sum())):  # NaN propagates into the sum
            raise ValueError(f"MuJoCo plant: the state became non-finite at t = {self.t:.4f} s "
                             f"(last pose {self.x})")
        self._read_state()
        self.t += dt_s

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions: MuJoCo's tendon lengths (q_j = Σ l_i), m."""
        return np.asarray(self.actuator_tuple())

    def actuator_tuple(self) -> tuple[float, ...]:
        """:meth:`actuator_positions` as a tuple of floats."""
        q = self._q
        if q is None:
            # the tendon lengths at the current state (mj_step leaves them at the last
            # RK4 stage's state)
            self._mj.mj_fwdPosition(self.model, self.data)
            q = tuple(self.data.ten_length.tolist())
            self._q = q
        return q

    @property
    def efforts(self) -> tuple[float, ...]:
        """The efforts acting now (after clipping)."""
        return self._u
