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
* contacts are off (the model has no geometry that could touch) and, with every plant
  effect off, there are no joint limits, damping or friction: the rigid, massless-cable
  limit the project's plant integrates.

Integrator: MuJoCo's classical RK4 at the scenario's ``plant_substep_s`` (the period
split into equal steps, as the project's plant does), the tensions held over the period.

The plant effects (:class:`sim_backend.effects.PlantEffects`, docs/simulation/mujoco.md),
each in MuJoCo's own terms so that MuJoCo stays an independent check of the own plant:

* **winch and elastic cable** (``drum_inertia_kgm2`` with ``cable_ea_n``): a body per winch
  on a **slide joint** whose coordinate s is the cable paid out since the start (the encoder
  reads q_m = q_m0 + s); the drum's inertia J/r² (its rotation reflected to the cable's
  axis) is the winch body's mass, not the joint's ``armature``: MuJoCo scales its dry
  friction constraint by the joint's inverse weight at the start, which leaves the armature
  out, so on an armature-only winch ``frictionloss`` would hold ~1 % of its force. The
  slide is perpendicular to gravity, so the winch's weight does no work. The winch body
  carries the tendon's first site, far out (:data:`WINCH_DISTANCE_M`) on a line through the
  first anchor, and slides along it: paying out shortens that segment by s, so the tendon length is
  WINCH_DISTANCE_M − s + Σ l_i and its stretch the geometric length less q_m. The cable is
  the tendon's ``stiffness`` EA/L (L = q_m + ``cable_extra_length_m``) and ``damping``
  ``cable_damping_s``·EA/L, with a dead band ``springlength = (0, WINCH_DISTANCE_M +
  q_m0)``: a slack cable pushes nothing. MuJoCo's tendon stiffness is a constant, so it is
  set once a control period, at the length paid out at mid-period (q_m + v_m dt/2); the motor
  acts on the winch joint;
* **drive-train friction**: MuJoCo's ``frictionloss`` (dry friction, a constraint of its
  solver) and ``damping`` (viscous) on the winch joint, or on the tendon itself when the
  cable is rigid (the drum then moves with the tendon length);
* **the torque loop's lag**: a ``general`` actuator with ``dyntype="filter"``, time
  constant 1/(2π ``torque_bandwidth_hz``), its activation (the applied effort) integrated
  by MuJoCo's RK4 with the rest of the state (``filterexact`` is exact only under Euler:
  under RK4 it reached 93.4 % after 3 time constants against 95.0 %); the **quantisation** is input-side,
  :func:`sim_backend.effects.quantise_efforts`, shared with the own plant;
* **static friction at the end effector**: ``frictionloss`` on the platform's joints (the
  planar robots' joints are their task axes);
* **external wrenches**: :class:`sim_backend.effects.WrenchSignal` (the same seeded signal
  as the own plant's) applied as MuJoCo's generalised force ``qfrc_applied`` on the task
  coordinates, once a control period;
* **payload change**: the platform body's ``body_mass`` grows at its time (a point mass at
  the centre of mass, as the own plant's).

Not modelled here, and refused by :func:`unmodelled_effects`: an elastic cable on a
massless drum (the own plant's quasi-static cable), static friction on a spatial
platform (a free joint's rotational degrees of freedom are not the task axes φ).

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
from sim_backend.plant import period_substeps

#: the install hint shown when MuJoCo is missing
INSTALL_HINT = "pip install 'paradapt[mujoco]' (or pip install mujoco)"
#: distance from each winch's site to its cable's first anchor at the start, m: far enough
#: that the site never reaches the anchor (the cable paid out stays below it)
WINCH_DISTANCE_M = 100.0
#: MuJoCo's dry friction (``frictionloss``) is a soft constraint: its reference time
#: constant, s (``solreffriction``; at least 2 steps) and impedance (``solimpfriction``).
#: MuJoCo's defaults (0.02 s; 0.9, 0.95) let a joint held by friction creep at ~1 cm/s under
#: a third of the friction force; these hold it stiffly, as real dry friction and the own
#: plant's tanh(v/1 mm/s) do (measured in docs/simulation/mujoco.md); a holding brake's
#: lock on its winch joint uses the same
FRICTION_SOLREF_S = 2e-3
FRICTION_SOLIMP = (0.99, 0.99, 0.001)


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


@dataclass(frozen=True)
class Winches:
    """One winch per actuator (see the module docstring).

    Attributes:
        sites: each winch's site at the start, world frame, (m, 3) m.
        axis: the direction a winch body moves as it pays cable out (towards the anchor), (3,).
        mass_kg: the drum's inertia reflected to its cable's axis, J/r², kg: the winch
            body's mass.
        joint_attrs: the winch joints' MJCF attributes (``frictionloss``, ``damping``).
    """

    sites: np.ndarray
    axis: np.ndarray
    mass_kg: float
    joint_attrs: dict[str, Any]


def _attrs(extra: dict[str, Any] | None) -> str:
    return "".join(f' {k}="{v if isinstance(v, str) else repr(v)}"'
                   for k, v in (extra or {}).items())


def cable_robot_xml(lay: CableLayout, timestep_s: float,
                    tendon_attrs: Sequence[dict[str, Any]] | None = None,
                    winches: Winches | None = None,
                    platform_joint_attrs: dict[str, Any] | None = None,
                    lag_s: float = 0.0) -> str:
    """The MJCF text of a cable robot (see the module docstring for what it holds).

    Args:
        lay: the geometry and inertia.
        timestep_s: MuJoCo's integration step, s.
        tendon_attrs: per actuator, extra ``<spatial>`` attributes (``stiffness``,
            ``damping``, ``frictionloss``); default none (rigid).
        winches: a winch joint per actuator, the tendon's first site on it and the motor
            acting on it; None: the motor acts on the tendon.
        platform_joint_attrs: extra attributes of the platform's joints (``frictionloss``);
            planar robots only.
        lag_s: the actuators' first-order lag time constant, s (0: a plain motor).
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
        if platform_joint_attrs:
            raise ValueError("a spatial platform's free joint takes no joint attributes")
        joints = '<freejoint name="platform"/>'
    else:
        ja = _attrs(platform_joint_attrs)
        joints = (f'<joint name="x" type="slide" axis="1 0 0"{ja}/>'
                  f'<joint name="y" type="slide" axis="0 1 0"{ja}/>')
        if lay.kind == "xyth":
            joints += f'<joint name="th" type="hinge" axis="0 0 1"{ja}/>'
    winch_bodies = ""
    if winches is not None:
        wa = _attrs(winches.joint_attrs)
        winch_bodies = "".join(
            f'<body name="w{j}" pos="{_f(p)}"><inertial pos="0 0 0" mass="{winches.mass_kg!r}" '
            f'diaginertia="1e-9 1e-9 1e-9"/><joint name="w{j}" type="slide" '
            f'axis="{_f(winches.axis)}"{wa}/><site name="w{j}"/></body>'
            for j, p in enumerate(winches.sites))
    anchor_sites = "".join(f'<site name="a{i}" pos="{_f(a)}"/>' for i, a in enumerate(lay.anchors))
    attach_sites = "".join(f'<site name="b{i}" pos="{_f(b)}"/>'
                           for i, b in enumerate(lay.attachments))
    tendons = []
    for j in range(lay.m):
        cables = [i for i in range(len(lay.actuator)) if lay.actuator[i] == j]
        if not cables:
            raise ValueError(f"actuator {j} winds no cable")
        attrs = _attrs((tendon_attrs or [{}] * lay.m)[j])
        path = '<pulley divisor="1"/>'.join(f'<site site="a{i}"/><site site="b{i}"/>'
                                            for i in cables)
        if winches is not None:
            path = f'<site site="w{j}"/>' + path
        tendons.append(f'<spatial name="t{j}"{attrs}>{path}</spatial>')
    target = (lambda j: f'joint="w{j}"') if winches is not None else (lambda j: f'tendon="t{j}"')
    if lag_s > 0:
        motors = "".join(f'<general name="u{j}" {target(j)} gear="-1" dyntype="filter" '
                         f'dynprm="{lag_s!r}" gainprm="1" biastype="none"/>'
                         for j in range(lay.m))
    else:
        motors = "".join(f'<motor name="u{j}" {target(j)} gear="-1"/>' for j in range(lay.m))
    brakes = ""
    if winches is not None:  # a holding brake per drum, off until it holds
        brakes = "<equality>" + "".join(
            f'<joint name="brake{j}" joint1="w{j}" polycoef="0 0 0 0 0" active="false" '
            f'solref="{max(FRICTION_SOLREF_S, 2.0 * timestep_s)!r} 1" '
            f'solimp="{_f(FRICTION_SOLIMP)}"/>' for j in range(lay.m)) + "</equality>"
    return (
        '<mujoco model="cable_robot">'
        f'<option timestep="{timestep_s!r}" integrator="RK4" gravity="{_f(lay.gravity)}">'
        '<flag contact="disable"/></option>'
        f'<worldbody>{anchor_sites}<body name="platform">{inertial}{joints}'
        f'{attach_sites}</body>{winch_bodies}</worldbody>'
        f'<tendon>{"".join(tendons)}</tendon>{brakes}<actuator>{motors}</actuator></mujoco>')


def _perpendicular(g: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to gravity ``g`` (z when there is none)."""
    for e in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        if abs(float(e @ g)) <= 1e-12 * max(1.0, float(np.linalg.norm(g))):
            return e
    e = np.cross(g, np.array([1.0, 0.0, 0.0]))
    if np.linalg.norm(e) < 1e-9:
        e = np.cross(g, np.array([0.0, 1.0, 0.0]))
    return e / np.linalg.norm(e)


def friction_attrs(coulomb: float, viscous: float, timestep_s: float) -> dict[str, Any]:
    """MJCF attributes of a joint's or tendon's friction: ``frictionloss`` (dry, N or N·m)
    with its stiff soft-constraint parameters, ``damping`` (viscous); {} when both are 0."""
    out: dict[str, Any] = {}
    if coulomb:
        out["frictionloss"] = float(coulomb)
        out["solreffriction"] = f"{max(FRICTION_SOLREF_S, 2.0 * timestep_s)!r} 1"
        out["solimpfriction"] = _f(FRICTION_SOLIMP)
    if viscous:
        out["damping"] = float(viscous)
    return out


def unmodelled_effects(robot: RobotModel, effects: Any) -> list[str]:
    """The scenario keys of ``effects`` the MuJoCo plant of ``robot`` does not model (each
    with the reason); empty when it models them all."""
    if effects is None or not getattr(effects, "any", False):
        return []
    out = []
    e = effects
    if getattr(robot, "actuator_kind", "") == "cable":
        if e.cable_ea_n > 0 and e.drum_inertia_kgm2 <= 0:
            out.append("plant.cable_ea_n without plant.drum_inertia_kgm2 (an elastic cable on a "
                       "massless drum, whose stretch only the encoders see; give the drum its "
                       "inertia, e.g. 1e-3 kg·m² as the lab preset)")
        if e.drum_inertia_kgm2 > 0 and e.cable_ea_n <= 0:
            out.append("plant.drum_inertia_kgm2 without plant.cable_ea_n (with rigid cables the "
                       "drum's inertia is the platform's)")
        desc = getattr(robot, "desc", None)
        if e.static_friction and desc is not None and desc.kind == "xyz":
            out.append("plant.static_friction on a spatial robot (MuJoCo's joint friction on "
                       "a free joint acts on its body-frame rotation, not on the task axes φ)")
        return out
    # the ARAS-Diamond
    if e.cable_ea_n or e.drum_inertia_kgm2:
        out.append("plant.cable_ea_n / plant.drum_inertia_kgm2 (cable effects; the ARAS-Diamond "
                   "has revolute joints)")
    if e.static_friction:
        out.append("plant.static_friction on the ARAS-Diamond (a task-space friction on φ, γ "
                   "has no joint of the MuJoCo model to act on)")
    if any(e.wrench_step) or any(e.wrench_sinusoid) or any(e.wrench_noise):
        out.append("plant.wrench on the ARAS-Diamond (the MuJoCo model takes no external "
                   "wrench)")
    if e.payload_kg:
        out.append("plant.payload.mass_kg on the ARAS-Diamond")
    return out


def refuse_unmodelled(robot: RobotModel, effects: Any) -> None:
    """Raise ValueError naming every effect key the MuJoCo plant does not model."""
    bad = unmodelled_effects(robot, effects)
    if bad:
        raise ValueError("MuJoCo does not model " + "; ".join(bad)
                         + ": turn it off or use plant.engine=paradapt")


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
        effects: the plant effects (:class:`sim_backend.effects.PlantEffects`; None or all
            off: the rigid robot), modelled as the module docstring says.
        initial_efforts: the efforts the plant is in equilibrium with at the start (the
            cables' pre-stretch, the lag's state); None: zero.

    Raises:
        ImportError: MuJoCo is not installed (the message says how to install it).
        ValueError: a bad substep, a robot the builder does not take, an effect it does not
            model (the message names the key).
    """

    method = "mujoco-rk4"

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Vector,
                 xdot0: Vector | None = None, substep_s: float = 5e-4, effects: Any = None,
                 initial_efforts: Vector | None = None) -> None:
        if not (substep_s > 0):
            raise ValueError(f"plant substep_s={substep_s!r} must be > 0 s")
        eff = effects if effects is not None and getattr(effects, "any", False) else None
        refuse_unmodelled(robot, eff)
        mj = import_mujoco()
        self._mj = mj
        self.robot = robot
        self.params = params
        self.n = robot.n
        self.substep_s = substep_s
        self.effects = eff
        self.layout = cable_layout(robot, params)
        m = robot.m
        lo = np.asarray(robot.effort_min, dtype=float)
        hi = np.asarray(robot.effort_max, dtype=float)
        u0 = np.clip(np.zeros(m) if initial_efforts is None
                     else np.asarray(initial_efforts, dtype=float), lo, hi)
        self._winch = eff is not None and eff.drum_inertia_kgm2 > 0
        winches: Winches | None = None
        tendon_attrs: list[dict[str, Any]] | None = None
        joint_attrs: dict[str, Any] | None = None
        lag_s = 0.0
        if eff is not None:
            if eff.torque_bandwidth_hz > 0:
                lag_s = 1.0 / (2.0 * math.pi * eff.torque_bandwidth_hz)
            if eff.static_friction:
                joint_attrs = friction_attrs(eff.static_friction, 0.0, substep_s)
            drive = friction_attrs(eff.drive_coulomb, eff.drive_viscous, substep_s)
            if self._winch:
                lay = self.layout
                first = [int(np.flatnonzero(lay.actuator == j)[0]) for j in range(m)]
                axis = _perpendicular(lay.gravity)
                m_drum = eff.drum_inertia_kgm2 / eff.drum_radius_m ** 2
                winches = Winches(lay.anchors[first] + WINCH_DISTANCE_M * axis, -axis,
                                  m_drum, drive)
            else:
                tendon_attrs = [dict(drive) for _ in range(m)]
        self.xml = cable_robot_xml(self.layout, substep_s, tendon_attrs, winches, joint_attrs,
                                   lag_s)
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
        self._u = tuple(float(v) for v in u0) if eff is not None else tuple(0.0 for _ in range(m))
        self._lag = lag_s > 0
        self._steps_for: tuple[float, int, float] = (math.nan, 1, 0.0)
        self._wext_at: tuple[float, np.ndarray] | None = None
        self._wext: np.ndarray | None = None
        self._xyz = self.layout.kind == "xyz"
        from sim_backend.effects import WrenchSignal

        self._signal = WrenchSignal(eff, self.n) if eff is not None else None
        if self._signal is not None and not self._signal.any:
            self._signal = None
        self._payload_done = eff is None or not eff.payload_kg
        self._platform = self.model.body("platform").id
        self.data.ctrl[:] = self._u
        if self._lag:
            self.data.act[:] = self._u  # the lag at the initial efforts
        self._qm0 = np.zeros(m)
        self._brake_eq_on = False
        #: holding brakes, as the own plant's (sim_backend.plant): per drum commanded
        #: closed, time left until it holds (s), the locked actuator length (m) or None
        self._brake_cmd = [False] * m
        self._brake_left = [math.inf] * m
        self.locked: list[float | None] = [None] * m
        self._frozen = False
        self._set_state(np.asarray(x0, dtype=float),
                        np.zeros(self.n) if xdot0 is None else np.asarray(xdot0, dtype=float))
        if self._winch:
            assert eff is not None
            self._ea, self._extra, self._tau_d = (eff.cable_ea_n, eff.cable_extra_length_m,
                                                  eff.cable_damping_s)
            self._wq = np.array([self.model.jnt_qposadr[self.model.joint(f"w{j}").id]
                                 for j in range(m)])
            self._wv = np.array([self.model.jnt_dofadr[self.model.joint(f"w{j}").id]
                                 for j in range(m)])
            q = np.asarray(self.data.ten_length, dtype=float) - WINCH_DISTANCE_M
            # pre-stretched by the initial efforts: EA/(q_m0 + extra)·(q − q_m0) = u0
            self._qm0 = (q - u0 * self._extra / self._ea) / (1.0 + u0 / self._ea)
            self.model.tendon_lengthspring[:, 0] = 0.0  # dead band below: a slack cable
            self.model.tendon_lengthspring[:, 1] = WINCH_DISTANCE_M + self._qm0
            self._set_cable_stiffness(self._qm0)
            mj.mj_forward(self.model, self.data)
            self._read_state()

    def _set_cable_stiffness(self, qm: np.ndarray) -> None:
        """Tendon stiffness EA/L and damping τ·EA/L at the paid-out length ``qm``."""
        k = self._ea / (np.asarray(qm) + self._extra)
        self.model.tendon_stiffness[:] = k
        self.model.tendon_damping[:] = self._tau_d * k

    # state conversion ----------------------------------------------------------------
    def _set_state(self, x: np.ndarray, xdot: np.ndarray) -> None:
        mj, d = self._mj, self.data
        n = self.n  # the platform's joints come first (then the winches')
        if not self._xyz:
            d.qpos[:n] = x
            d.qvel[:n] = xdot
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
            n = self.n
            self.x = tuple(d.qpos[:n].tolist())
            self.xdot = tuple(d.qvel[:n].tolist())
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
        if self.effects is not None and self.effects.torque_step > 0:
            from sim_backend.effects import quantise_efforts

            self._u = tuple(float(v) for v in quantise_efforts(
                self._u, self.effects.torque_step, self._lo, self._hi))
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

    def _apply_wrench(self, w: np.ndarray | None) -> None:
        if w is None:
            return
        if not self._xyz:
            self.data.qfrc_applied[:self.n] = w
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

    def _add_payload(self, kg: float) -> None:
        """The platform body's mass grows by ``kg`` (at its centre of mass). MuJoCo keeps the
        constant mass matrix of bodies on slide joints (``dof_M0``) from the compiled mass,
        so the model's constants are recomputed (``mj_setConst``, on a scratch MjData: it
        moves that data to qpos0), and the cables' rest lengths it resets are set again."""
        mj = self._mj
        self.model.body_mass[self._platform] += kg
        mj.mj_setConst(self.model, mj.MjData(self.model))
        if self._winch:
            self.model.tendon_lengthspring[:, 0] = 0.0
            self.model.tendon_lengthspring[:, 1] = WINCH_DISTANCE_M + self._qm0
        self._payload_done = True

    def _count_winch_brakes(self, dt_s: float) -> None:
        """With winch joints a brake holds its drum: the winch joint's equality constraint
        (off until then) locks it where it was when the brake closed; the elastic cable
        still carries the platform."""
        d = self.data
        for i in range(len(self.locked)):
            eq = self.model.equality(f"brake{i}").id
            if self._brake_cmd[i] and self.locked[i] is None:
                self._brake_left[i] -= dt_s
                if self._brake_left[i] <= 1e-12:
                    s = float(d.qpos[self._wq[i]])
                    self.locked[i] = float(self._qm0[i]) + s
                    self.model.eq_data[eq, 0] = s
            d.eq_active[eq] = self.locked[i] is not None  # a released brake opens at once
        self._brake_eq_on = bool(np.any(d.eq_active))

    def _mass_matrix(self) -> np.ndarray:
        mm = getattr(self.robot, "mass_matrix", None)
        if mm is None:
            return np.ones(1)
        return np.asarray(mm(np.asarray(self.x), self.params.dyn), dtype=float)

    def advance(self, dt_s: float) -> None:
        """Integrate over dt_s with the held efforts (the effects' time-dependent inputs —
        payload, wrench, the cables' stiffness at their length — set at the period's start)."""
        pending = self._wext_at
        if pending is not None and self.t >= pending[0] - 1e-12:
            self._wext = pending[1]
            self._wext_at = None
        eff = self.effects
        if not self._payload_done and eff is not None and self.t >= eff.payload_t_s - 1e-12:
            self._add_payload(eff.payload_kg)
        if dt_s != self._steps_for[0]:
            self._steps_for = period_substeps(dt_s, self.substep_s)
            self.model.opt.timestep = self._steps_for[2]
        _, steps, h = self._steps_for
        w = self._wext
        if self._signal is not None:
            w = self._signal.add_to(np.zeros(self.n) if w is None else np.array(w), self.t, dt_s)
        self._apply_wrench(w)
        if self._frozen:
            self.t += dt_s
            return
        if self._winch:
            d = self.data
            self._set_cable_stiffness(self._qm0 + d.qpos[self._wq] + 0.5 * dt_s * d.qvel[self._wv])
            if any(self._brake_cmd) or self._brake_eq_on:
                self._count_winch_brakes(dt_s)
            self._mj.mj_step(self.model, self.data, steps)
        elif any(self._brake_cmd):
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
        """:meth:`actuator_positions` as a tuple of floats: with winch joints the drums'
        paid-out lengths q_m0 + s (what the encoders read), else the tendon lengths."""
        q = self._q
        if q is None and self._winch:
            q = tuple((self._qm0 + self.data.qpos[self._wq]).tolist())
            self._q = q
        if q is None:
            # the tendon lengths at the current state (mj_step leaves them at the last
            # RK4 stage's state)
            self._mj.mj_fwdPosition(self.model, self.data)
            q = tuple(self.data.ten_length.tolist())
            self._q = q
        return q

    @property
    def efforts(self) -> tuple[float, ...]:
        """The efforts the drives apply now (after clipping and quantisation; with a
        torque lag its state, MuJoCo's actuator activation)."""
        if self._lag:
            return tuple(self.data.act.tolist())
        return self._u

    @property
    def tensions(self) -> tuple[float, ...]:
        """The cables' tensions acting on the platform now: with winch joints the tendons'
        spring and damping forces (MuJoCo's tendon state); with rigid cables the drives'
        efforts (the tendon friction not included)."""
        mj, d = self._mj, self.data
        mj.mj_fwdPosition(self.model, d)
        mj.mj_fwdVelocity(self.model, d)
        if self._winch:  # the cable's spring and damping (the motor acts on the drum)
            k = np.asarray(self.model.tendon_stiffness)
            c = np.asarray(self.model.tendon_damping)
            stretch = np.asarray(d.ten_length) - np.asarray(self.model.tendon_lengthspring[:, 1])
            return tuple((k * np.maximum(stretch, 0.0) + c * np.asarray(d.ten_velocity)).tolist())
        return tuple(float(v) for v in self.efforts)
