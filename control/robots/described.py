"""A cable robot derived from a description (pure data), not written by hand.

Three platform kinds (task coordinates X, SI):

* ``xy`` — planar point mass, X = (x, y) in m;
* ``xyth`` — planar rigid body, X = (x, y, θ): θ the absolute platform angle in rad
  (no singularity anywhere in the plane);
* ``xyz`` — spatial rigid body, X = (p, φ): p in m and φ the **rotation vector of the
  platform about its home orientation** R₀, R = exp([φ]×) R₀ (rad). The representation
  is singular only at |φ| = 2π and unique for |φ| < π; a description's orientation range
  is limited to |φ_i| ≤ π/2 (checked by :mod:`paradapt.robotfile`), well inside it. The
  simulator integrates φ itself, so R = exp([φ]×) R₀ is a rotation matrix at every step
  (no drift off SO(3) to re-normalise away).

Kinematics. Cable i runs from the base anchor a_i (world frame) to the attachment b_i
(platform frame, relative to the platform's reference point p); its length is
l_i = |a_i − p − R b_i| and its unit vector ŝ_i = (a_i − p − R b_i)/l_i. Actuator j winds
the cables of its group G_j in series (q_j = Σ_{i∈G_j} l_i), each carrying its tension
u_j (the Kamal-ol-molk's parallelograms). Column j of Jᵀ is
Σ_{i∈G_j} [ŝ_i ; Hᵀ (R b_i × ŝ_i)], H = T(φ) the left Jacobian of SO(3) for ``xyz``
(ω = T(φ) φ̇) and 1 for ``xyth``; Jᵀ = −(∂q/∂X)ᵀ.

Regressor form (the paper's (35)–(36) trick): with the *measured* cable lengths l_i,
ŝ_i = (a_i − p − R b_i)/l_i and R b_i × ŝ_i = (R b_i × a_i − R b_i × p)/l_i are affine in
the anchor coordinates, so every anchor coordinate declared uncertain (a named
parameter, possibly shared by several anchors) enters Jᵀ = Y0 + Σ θ_k Y_k linearly.
For an actuator with one cable the measured length is q_j itself; for a group of several
cables the individual lengths cannot be read from one encoder in general, so they are
computed from the measured pose with the *nominal* anchors (:meth:`measured_lengths`; the
hand-written Kamal-ol-molk model instead uses its rectangle's British-flag identity).

Dynamics (Newton–Euler at p, projected on X by virtual work): with first moment
h = m c (platform frame) and inertia I_p about p (platform frame),
f = m(a − g) + α × Rh + ω × (ω × Rh), τ = Rh × (a − g) + R I_p Rᵀ α + ω × (R I_p Rᵀ ω),
generalised force [f ; Hᵀ τ], α = T φ̈ + Ṫ φ̇. θ_m = (m, m c, I_p) is linear:
``xy`` θ_m = [m]; ``xyth`` [m, mcx, mcy, Izz] (Izz about p); ``xyz``
[m, mcx, mcy, mcz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (about p, platform frame).
The regressor's velocity slots are split as C(X, Ẋ) ξ2 = Hᵀ(ω(Ẋ) × (ω(ξ2) × Rh), …,
Ṫ(Ẋ) ξ2): exact whenever ξ2 = Ẋ, which is how Theorem 1 and the nominal law call it
(Y_m(Ẍ_d, Ẋ_d, X)); Ṁ − 2C is not claimed skew for this split (Remark 1 is not
supported on described spatial robots).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from control.described_kernels import compiled_kernels
from control.distribution import distribute_wrench
from control.robots.base import ParameterSet, RobotModel
from control.robots.rigid_body import (  # noqa: F401  (re-exported: the models' API)
    _cross,
    _cross2,
    _jl_coeffs,
    _lmat,
    _rot2,
    expm_so3,
    hat,
    left_jacobian,
    left_jacobian_and_dot,
    left_jacobian_dot,
    rotation_and_jacobians,
)

KINDS = ("xy", "xyth", "xyz")
TASK_AXES = {"xy": ("x", "y"), "xyth": ("x", "y", "th"),
             "xyz": ("x", "y", "z", "rx", "ry", "rz")}


@dataclass(frozen=True)
class CableDesc:
    """One cable: base anchor (world, m; each coordinate a number or a parameter name),
    platform attachment (platform frame, m, relative to the reference point), actuator
    index (0-based) that winds it."""

    name: str
    anchor: tuple[float | str, ...]
    attachment: tuple[float, ...]
    actuator: int


@dataclass(frozen=True)
class ActuatorDesc:
    """One actuator (drum): tension limits in N and drum radius in m."""

    name: str
    tension_min_n: float
    tension_max_n: float
    drum_radius_m: float


@dataclass(frozen=True)
class KinParam:
    """An uncertain (adapted) geometric quantity: nominal and true value in m."""

    name: str
    nominal: float
    true: float


@dataclass(frozen=True)
class RobotDescription:
    """A validated cable-robot description (SI units; see :mod:`paradapt.robotfile`).

    Attributes:
        name: robot name (reports, logs).
        kind: ``xy`` | ``xyth`` | ``xyz``.
        mass_kg, com_m: platform mass and centre of mass (platform frame, relative to p).
        inertia_kgm2: about the centre of mass, platform frame: (Izz,) planar,
            (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) spatial; () for ``xy``.
        gravity_m_s2: gravity vector in the world frame (2 entries planar, 3 spatial).
        cables, actuators, params: see the classes above.
        home: home pose in task coordinates (``xyz``: position and φ = 0).
        home_rotation: R₀ as a rotation vector, rad (``xyz`` only).
        workspace_lo, workspace_hi: task-space box the robot must stay in (SI).
        true_mass_kg: the plant's mass (defaults to ``mass_kg``).
    """

    name: str
    kind: str
    mass_kg: float
    com_m: tuple[float, ...]
    inertia_kgm2: tuple[float, ...]
    gravity_m_s2: tuple[float, ...]
    cables: tuple[CableDesc, ...]
    actuators: tuple[ActuatorDesc, ...]
    params: tuple[KinParam, ...]
    home: tuple[float, ...]
    workspace_lo: tuple[float, ...]
    workspace_hi: tuple[float, ...]
    home_rotation: tuple[float, ...] = (0.0, 0.0, 0.0)
    source: str = "<description>"
    extra: dict = field(default_factory=dict)



def description_to_json(desc: RobotDescription) -> str:
    """``desc`` as JSON text (pure data: what another process needs to build the same
    robot with :func:`description_from_json`)."""
    import json

    return json.dumps(dataclasses.asdict(desc), allow_nan=False)


def description_from_json(text: str) -> RobotDescription:
    """The :class:`RobotDescription` that :func:`description_to_json` wrote.

    Raises:
        ValueError: not such a JSON text (a key missing or of another shape).
    """
    import json

    try:
        d = json.loads(text)
        return RobotDescription(
            **{**d,
               "com_m": tuple(d["com_m"]), "inertia_kgm2": tuple(d["inertia_kgm2"]),
               "gravity_m_s2": tuple(d["gravity_m_s2"]), "home": tuple(d["home"]),
               "workspace_lo": tuple(d["workspace_lo"]), "workspace_hi": tuple(d["workspace_hi"]),
               "home_rotation": tuple(d["home_rotation"]),
               "cables": tuple(CableDesc(c["name"], tuple(c["anchor"]), tuple(c["attachment"]),
                                         int(c["actuator"])) for c in d["cables"]),
               "actuators": tuple(ActuatorDesc(**a) for a in d["actuators"]),
               "params": tuple(KinParam(**k) for k in d["params"])})
    except (KeyError, TypeError, json.JSONDecodeError) as exc:
        raise ValueError(f"not a robot description's JSON: {exc}") from None


class DescribedCableRobot(RobotModel):
    """A :class:`RobotModel` derived from a :class:`RobotDescription`; see the module doc."""

    actuator_kind = "cable"
    task_unit = "m"  # orientation axes are in rad (named th, rx, ry, rz)
    accel_uses_velocity = True

    def __init__(self, desc: RobotDescription) -> None:
        if desc.kind not in KINDS:
            raise ValueError(f"kind={desc.kind!r} unknown; allowed: {', '.join(KINDS)}")
        self.desc = desc
        self.name = desc.name
        self.kind = desc.kind
        self.d = 3 if desc.kind == "xyz" else 2
        self.n = {"xy": 2, "xyth": 3, "xyz": 6}[desc.kind]
        self.m = len(desc.actuators)
        self.mc = len(desc.cables)
        self.task_axes = TASK_AXES[desc.kind]
        self.kin_names = tuple(p.name for p in desc.params)
        self.dyn_names = {"xy": ("m",), "xyth": ("m", "mcx", "mcy", "Izz"),
                          "xyz": ("m", "mcx", "mcy", "mcz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz",
                                  "Iyz")}[desc.kind]
        units = {"m": "kg", "mcx": "kg·m", "mcy": "kg·m", "mcz": "kg·m"}
        self.param_units = {**{k: "m" for k in self.kin_names},
                            **{k: units.get(k, "kg·m²") for k in self.dyn_names}}
        self.effort_min = np.array([a.tension_min_n for a in desc.actuators], dtype=float)
        self.effort_max = np.array([a.tension_max_n for a in desc.actuators], dtype=float)
        self.drum_radius_m = np.array([a.drum_radius_m for a in desc.actuators], dtype=float)
        if self.m < self.n + 1:
            raise ValueError(f"{desc.name}: {self.m} actuators for n = {self.n} task coordinates; "
                             "a cable robot needs m >= n + 1")
        index = {p.name: k for k, p in enumerate(desc.params)}
        self._a_const = np.zeros((self.mc, self.d))
        occ: list[tuple[int, int, int]] = []  # (param k, cable i, coordinate c)
        for i, cab in enumerate(desc.cables):
            for c, v in enumerate(cab.anchor):
                if isinstance(v, str):
                    occ.append((index[v], i, c))
                else:
                    self._a_const[i, c] = float(v)
        self._occ = np.array(occ, dtype=int).reshape(-1, 3)
        self._anchor_cache: dict[bytes, np.ndarray] = {}
        self._g = np.asarray(desc.gravity_m_s2, dtype=float)
        self._b = np.array([c.attachment for c in desc.cables], dtype=float).reshape(self.mc, self.d)
        self._act = np.array([c.actuator for c in desc.cables], dtype=int)
        self._group = np.zeros((self.mc, self.m))
        self._group[np.arange(self.mc), self._act] = 1.0
        self.grouped = bool(self.mc != self.m)
        self._sizes = np.bincount(self._act, minlength=self.m)
        self._single = self._sizes[self._act] == 1  # cables whose actuator winds them alone
        self._r0 = expm_so3(np.asarray(desc.home_rotation, dtype=float)) if self.d == 3 else None
        self._nominal = ParameterSet(np.array([p.nominal for p in desc.params], dtype=float),
                                     self._dyn_params(desc.mass_kg))
        self._true = ParameterSet(np.array([p.true for p in desc.params], dtype=float),
                                  self._dyn_params(float(desc.extra.get("true_mass_kg",
                                                                        desc.mass_kg))))
        anchors = self.anchors(self._true.kin)
        self.frame_size_m = float(np.max(np.ptp(anchors, axis=0)))
        rad = float(np.max(np.linalg.norm(self._b, axis=1))) if self.mc else 0.0
        self.platform_radius_m = rad
        self.sample_box = (np.asarray(desc.workspace_lo), np.asarray(desc.workspace_hi))
        self.home = np.asarray(desc.home, dtype=float)
        #: scale of each parameter: the frame size for geometry, the value (or m·r, m·r²)
        #: for dynamics; the default scenario's initial errors are fractions of these
        self.error_scale = self._error_scales()

    # --- parameters ----------------------------------------------------------------
    def _dyn_params(self, mass: float) -> np.ndarray:
        d = self.desc
        c = np.asarray(d.com_m, dtype=float)
        if self.kind == "xy":
            return np.array([mass])
        if self.kind == "xyth":
            izz = d.inertia_kgm2[0] + mass * float(c @ c)
            return np.array([mass, mass * c[0], mass * c[1], izz])
        ixx, iyy, izz, ixy, ixz, iyz = d.inertia_kgm2
        ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        ip = ic + mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
        return np.array([mass, *(mass * c), ip[0, 0], ip[1, 1], ip[2, 2], ip[0, 1], ip[0, 2],
                         ip[1, 2]])

    def _error_scales(self) -> np.ndarray:
        dyn = self._true.dyn
        mass = float(dyn[0])
        r = max(self.platform_radius_m, 0.05)
        sc = [self.frame_size_m] * len(self.kin_names)
        if self.kind == "xy":
            sc.append(mass)
        elif self.kind == "xyth":
            sc += [mass, mass * r, mass * r, max(abs(float(dyn[3])), mass * r * r / 10)]
        else:
            inert = max(float(np.mean(dyn[4:7])), mass * r * r / 10)
            sc += [mass, mass * r, mass * r, mass * r] + [inert] * 6
        return np.asarray(sc, dtype=float)

    def nominal_parameters(self) -> ParameterSet:
        """The description's nominal anchors and its dynamic parameters."""
        return self._nominal

    def true_parameters(self) -> ParameterSet:
        """The description's true anchors (default: the nominal ones) for the plant."""
        return self._true

    def anchors(self, kin: np.ndarray) -> np.ndarray:
        """Base anchors (mc, d) in m for kinematic parameters ``kin``."""
        key = np.asarray(kin, dtype=float).tobytes()
        hit = self._anchor_cache.get(key)
        if hit is not None:
            return hit
        a = self._anchors(kin)
        if len(self._anchor_cache) > 64:
            self._anchor_cache.clear()
        self._anchor_cache[key] = a
        return a

    def _anchors(self, kin: np.ndarray) -> np.ndarray:
        a = self._a_const.copy()
        if len(self._occ):
            a[self._occ[:, 1], self._occ[:, 2]] = np.asarray(kin, dtype=float)[self._occ[:, 0]]
        return a

    # --- geometry ------------------------------------------------------------------
    def _pose(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(p, R, T) for task coordinates x (R None for xy, T None for planar)."""
        if self.kind == "xy":
            return x[:2], None, None
        if self.kind == "xyth":
            return x[:2], _rot2(float(x[2])), None
        phi = x[3:6]
        return x[:3], expm_so3(phi) @ self._r0, left_jacobian(phi)

    def cable_vectors(self, x: np.ndarray, kin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v, r): v_i = a_i − p − R b_i (mc, d) and r_i = R b_i, m."""
        x = np.asarray(x, dtype=float)
        p, rot, _ = self._pose(x)
        r = self._b if rot is None else self._b @ rot.T
        return self.anchors(kin) - p - r, r

    def cable_lengths(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """Length of every cable (mc,), m."""
        v, _ = self.cable_vectors(x, params.kin)
        return np.sqrt(np.einsum("ij,ij->i", v, v))

    def actuator_positions(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """q_j = Σ_{i∈G_j} l_i, m (inverse kinematics)."""
        return self.cable_lengths(x, params) @ self._group

    def measured_lengths(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Cable lengths from the encoders: q_j for a cable wound alone, else from the
        measured pose with the nominal anchors (see the module docstring)."""
        q = np.asarray(q, dtype=float)
        if not self.grouped:
            return q[self._act]
        lengths = self.cable_lengths(x, self._nominal)
        return np.where(self._single, q[self._act], lengths)

    def _columns(self, x: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-cable (Y0, Yk) of shapes (n, mc) and (ℓ, n, mc)."""
        x = np.asarray(x, dtype=float)
        if not np.all(lengths > 0.0):
            raise ValueError(f"non-positive cable length {lengths.tolist()} m")
        inv = 1.0 / lengths
        p, rot, t = self._pose(x)
        d, n = self.d, self.n
        r = self._b if rot is None else self._b @ rot.T
        v0 = self._a_const - p - r
        y0 = np.empty((n, self.mc))
        y0[:d] = (v0 * inv[:, None]).T
        ell = len(self.kin_names)
        yk = np.zeros((ell, n, self.mc))
        ko, io, co = self._occ[:, 0], self._occ[:, 1], self._occ[:, 2]
        yk[ko, co, io] = inv[io]
        if self.kind == "xyth":
            y0[2] = _cross2(r, self._a_const - p) * inv
            # r × e_x = −r_y, r × e_y = r_x
            yk[ko, 2, io] = np.where(co == 0, -r[io, 1], r[io, 0]) * inv[io]
        elif self.kind == "xyz":
            assert t is not None
            mom = _cross(r, self._a_const - p) * inv[:, None]  # (mc, 3)
            y0[3:] = t.T @ mom.T
            e = np.eye(3)[co]
            momk = _cross(r[io], e) * inv[io][:, None]  # (occ, 3)
            yk[ko, 3:, io] = momk @ t
        return y0, yk

    def jt_terms_from_lengths(self, x: np.ndarray,
                              lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Y0, Yk) of Jᵀ per actuator from given cable lengths (mc,)."""
        y0, yk = self._columns(x, np.asarray(lengths, dtype=float))
        if self.grouped:
            return y0 @ self._group, yk @ self._group
        return y0, yk

    def jt_terms(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.jt_terms_from_lengths(x, self.measured_lengths(x, q))

    def wrench_matrix(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """Jᵀ(X; θ_k) with the lengths those parameters give (no measurement): (n, m)."""
        lengths = self.cable_lengths(x, params)
        y0, yk = self.jt_terms_from_lengths(x, lengths)
        return y0 + np.tensordot(np.asarray(params.kin, dtype=float), yk, axes=1)

    # --- dynamics ------------------------------------------------------------------
    def dyn_regressor(self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray,
                      xi2: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        g = np.asarray(self.desc.gravity_m_s2, dtype=float)
        xi1 = np.asarray(xi1, dtype=float)
        if self.kind == "xy":
            return (xi1 - g)[:, None]
        xdot = np.asarray(xdot, dtype=float)
        xi2 = np.asarray(xi2, dtype=float)
        if self.kind == "xyth":
            rot = _rot2(float(x[2]))
            a = xi1[:2] - g
            al = float(xi1[2])
            w1w2 = float(xdot[2] * xi2[2])
            y = np.zeros((3, 4))
            y[:2, 0] = a
            for j in (0, 1):
                u = rot[:, j]
                y[0, 1 + j] = -al * u[1] - w1w2 * u[0]
                y[1, 1 + j] = al * u[0] - w1w2 * u[1]
                y[2, 1 + j] = u[0] * a[1] - u[1] * a[0]
            y[2, 3] = al
            return y
        phi = x[3:6]
        return self._regressor_xyz(x, xdot, xi1, xi2, expm_so3(phi) @ self._r0, left_jacobian(phi))

    def _regressor_xyz(self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray,
                       rot: np.ndarray, t: np.ndarray,
                       tdot: np.ndarray | None = None) -> np.ndarray:
        phi = x[3:6]
        w1 = t @ xdot[3:6]
        w2 = t @ xi2[3:6]
        if tdot is None:
            tdot = left_jacobian_dot(phi, xdot[3:6])
        alpha = t @ xi1[3:6] + tdot @ xi2[3:6]
        a = (xi1[:3] - self._g).tolist()
        # scalar Python on 3-vectors: ~3× faster than the same algebra in small numpy calls
        rr = rot.tolist()
        tt = t.tolist()
        al, v1, v2 = alpha.tolist(), w1.tolist(), w2.tolist()
        r3 = range(3)
        # body-frame α, ω(Ẋ), ω(ξ2): Rᵀ v
        alb = [rr[0][k] * al[0] + rr[1][k] * al[1] + rr[2][k] * al[2] for k in r3]
        w1b = [rr[0][k] * v1[0] + rr[1][k] * v1[1] + rr[2][k] * v1[2] for k in r3]
        w2b = [rr[0][k] * v2[0] + rr[1][k] * v2[1] + rr[2][k] * v2[2] for k in r3]
        # force rows, first-moment columns: ([α]× + [ω1]×[ω2]×) R  (R[v]×Rᵀ = [Rv]×)
        d12 = v1[0] * v2[0] + v1[1] * v2[1] + v1[2] * v2[2]
        m1 = [[0.0, -al[2], al[1]], [al[2], 0.0, -al[0]], [-al[1], al[0], 0.0]]
        for i in r3:
            for k in r3:
                m1[i][k] += v2[i] * v1[k]
            m1[i][i] -= d12
        # Tᵀ R and −Tᵀ [a]× R
        tr = [[tt[0][i] * rr[0][k] + tt[1][i] * rr[1][k] + tt[2][i] * rr[2][k] for k in r3]
              for i in r3]
        ha = [[a[1] * rr[2][k] - a[2] * rr[1][k] for k in r3],
              [a[2] * rr[0][k] - a[0] * rr[2][k] for k in r3],
              [a[0] * rr[1][k] - a[1] * rr[0][k] for k in r3]]
        # L(α_b) + [ω1_b]× L(ω2_b), 3 × 6, with L(v) = [[v0,0,0,v1,v2,0],[0,v1,0,v0,0,v2],[0,0,v2,0,v0,v1]]
        u0, u1, u2 = w2b
        lw = ((u0, 0.0, 0.0, u1, u2, 0.0), (0.0, u1, 0.0, u0, 0.0, u2), (0.0, 0.0, u2, 0.0, u0, u1))
        h0, h1, h2 = w1b
        hw = ((0.0, -h2, h1), (h2, 0.0, -h0), (-h1, h0, 0.0))
        b0, b1, b2 = alb
        q = [[b0, 0.0, 0.0, b1, b2, 0.0], [0.0, b1, 0.0, b0, 0.0, b2], [0.0, 0.0, b2, 0.0, b0, b1]]
        for i in r3:
            hi0, hi1, hi2 = hw[i]
            qi = q[i]
            for c in range(6):
                qi[c] += hi0 * lw[0][c] + hi1 * lw[1][c] + hi2 * lw[2][c]
        rows = []
        for i in r3:
            rows.append([a[i]] + [m1[i][0] * rr[0][k] + m1[i][1] * rr[1][k] + m1[i][2] * rr[2][k]
                                  for k in r3] + [0.0] * 6)
        for i in r3:
            mom = [-(tt[0][i] * ha[0][k] + tt[1][i] * ha[1][k] + tt[2][i] * ha[2][k]) for k in r3]
            ine = [tr[i][0] * q[0][c] + tr[i][1] * q[1][c] + tr[i][2] * q[2][c] for c in range(6)]
            rows.append([0.0] + mom + ine)
        return np.array(rows)

    def mass_matrix(self, x: np.ndarray, dyn: np.ndarray) -> np.ndarray:
        """M(X; θ_m), (n, n)."""
        x = np.asarray(x, dtype=float)
        mass = float(dyn[0])
        if self.kind == "xy":
            return mass * np.eye(2)
        if self.kind == "xyth":
            hw = _rot2(float(x[2])) @ np.asarray(dyn[1:3])
            return np.array([[mass, 0.0, -hw[1]], [0.0, mass, hw[0]], [-hw[1], hw[0], dyn[3]]])
        phi = x[3:6]
        return self._mass_xyz(dyn, expm_so3(phi) @ self._r0, left_jacobian(phi))

    def _mass_xyz(self, dyn: np.ndarray, rot: np.ndarray, t: np.ndarray) -> np.ndarray:
        mass = float(dyn[0])
        hw = rot @ np.asarray(dyn[1:4])
        ixx, iyy, izz, ixy, ixz, iyz = dyn[4:10]
        ib = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        hh = hat(hw)
        m = np.empty((6, 6))
        m[:3, :3] = mass * np.eye(3)
        m[:3, 3:] = -hh @ t
        m[3:, :3] = t.T @ hh
        m[3:, 3:] = t.T @ (rot @ ib @ rot.T) @ t
        return m

    def forward_dynamics(self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray,
                         params: ParameterSet, w_ext: np.ndarray | None = None) -> np.ndarray:
        """Ẍ for tensions u with the given (true) parameters; ``w_ext`` an external
        generalised force on X (N, N·m), e.g. a disturbance in a test. (The plant's path:
        the pose's R and T are computed once; equal to M⁻¹(wrench_matrix·u − Y_m(0, Ẋ, Ẋ)θ_m).)"""
        x = np.asarray(x, dtype=float)
        xdot = np.asarray(xdot, dtype=float)
        uc = np.asarray(u, dtype=float)[self._act]
        if self.kind == "xyz" and w_ext is None:
            kernels = compiled_kernels()  # the same arithmetic compiled (numba), when present
            if kernels is not None and x.shape == (6,) and xdot.shape == (6,):
                out = np.empty(6)
                if kernels["forward"](x, xdot, uc, self.anchors(params.kin), self._b, self._r0,
                                      self._g, np.asarray(params.dyn, dtype=float), out) == 0:
                    return out
        p, rot, t = self._pose(x)
        r = self._b if rot is None else self._b @ rot.T
        v = self.anchors(params.kin) - p - r
        s = v / np.sqrt(np.einsum("ij,ij->i", v, v))[:, None]
        q_force = np.empty(self.n)
        q_force[:self.d] = uc @ s
        if self.kind == "xyth":
            q_force[2] = float(_cross2(r, s) @ uc)
        elif self.kind == "xyz":
            assert t is not None
            q_force[3:] = t.T @ (uc @ _cross(r, s))
        if w_ext is not None:
            q_force = q_force + w_ext
        if self.kind == "xyz":
            assert rot is not None and t is not None
            bias = self._regressor_xyz(x, xdot, np.zeros(6), xdot, rot, t) @ params.dyn
            mm = self._mass_xyz(params.dyn, rot, t)
        else:
            bias = self.dyn_regressor(x, xdot, np.zeros(self.n), xdot) @ params.dyn
            mm = self.mass_matrix(x, params.dyn)
        return np.linalg.solve(mm, q_force - bias)

    def energy(self, x: np.ndarray, xdot: np.ndarray, params: ParameterSet) -> float:
        """Kinetic + gravitational potential energy, J (for the free-motion test)."""
        x = np.asarray(x, dtype=float)
        xdot = np.asarray(xdot, dtype=float)
        ke = 0.5 * float(xdot @ self.mass_matrix(x, params.dyn) @ xdot)
        g = np.asarray(self.desc.gravity_m_s2, dtype=float)
        p, rot, _ = self._pose(x)
        dyn = params.dyn
        h = np.zeros(self.d) if self.kind == "xy" else np.asarray(dyn[1:1 + self.d])
        hw = h if rot is None else rot @ h
        return ke - float(g @ (dyn[0] * p + hw))

    # --- effort distribution (m − n ≥ 1) ---------------------------------------------
    def distribute_effort(self, jt_hat: np.ndarray, w: np.ndarray, u_min: float, u_max: float,
                          mu1: float, mu2: float) -> tuple[list[float], bool]:
        """Tensions u with Ĵᵀ u = w, each in [u_min, u_max] when possible
        (:func:`control.distribution.distribute_wrench`), the preferred level
        u_min + μ2/(μ1+μ2)·(u_max − u_min) as Remark 4's (29) weights it."""
        lo = np.maximum(self.effort_min, u_min)
        hi = np.minimum(self.effort_max, u_max)
        u, feasible = distribute_wrench(jt_hat, w, lo, hi, level=mu2 / (mu1 + mu2))
        return u.tolist(), feasible

    def holding_tensions(self, x: np.ndarray, params: ParameterSet, lo: np.ndarray,
                         hi: np.ndarray, level: float) -> tuple[np.ndarray, bool]:
        """Statics: tensions u in [lo, hi] (N) with Jᵀ(X; θ_k) u = Y_m(X, 0, 0, 0) θ_m, the
        generalised weight of the platform at rest at pose X, nearest the preferred level
        (the distribution the law uses, :func:`control.distribution.distribute_wrench`);
        ``feasible`` False when no tensions in the limits carry it (then the nearest ones,
        clipped). What the safe stop holds while the brakes close."""
        x = np.asarray(x, dtype=float)
        zero = np.zeros(self.n)
        w = self.dyn_regressor(x, zero, zero, zero) @ np.asarray(params.dyn, dtype=float)
        lo_ = np.maximum(self.effort_min, np.asarray(lo, dtype=float))
        hi_ = np.minimum(self.effort_max, np.asarray(hi, dtype=float))
        u, feasible = distribute_wrench(self.wrench_matrix(x, params), w, lo_, hi_, level)
        return np.asarray(u, dtype=float), bool(feasible)

    @property
    def hangs_on_cables(self) -> bool:
        """Whether gravity acts in the task space (a suspended robot: its weight is carried
        by the cables, and a stop that lets them go drops the platform)."""
        zero = np.zeros(self.n)
        w = self.dyn_regressor(self.home, zero, zero, zero) @ self.nominal_parameters().dyn
        return bool(np.any(np.abs(w[:self.d]) > 0.0))

    def fast_law(self, law):  # noqa: ANN001, ANN201 - a Law
        """The same law by the step arranged for this robot
        (:class:`control.described_step.DescribedTheorem1`, equal to rounding) when ``law``
        is the generic Theorem-1 or non-adaptive step; else ``law`` itself. Every setting
        of ``law`` (adaptation config, nominal values) is carried over."""
        from control.described_step import DescribedTheorem1
        from control.laws import Nominal, Theorem1

        if type(law) not in (Theorem1, Nominal) or law.robot is not self:
            return law
        fast = DescribedTheorem1(law.robot, law.gains, law.effort, law.theta_k0, law.theta_m0,
                                 law.box_k, law.box_m, adaptive=law.adaptive, adapt=law.adapt,
                                 theta_k_nom=law.theta_k_nom, theta_m_nom=law.theta_m_nom)
        fast.name = law.name
        return fast

    # --- workspace -----------------------------------------------------------------
    def axis_units(self) -> tuple[str, ...]:
        """"m" on the position axes, "rad" on the orientation axes (th, rx, ry, rz)."""
        return tuple("m" if i < self.d else "rad" for i in range(self.n))

    def workspace_box(self, margin: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The description's workspace box, widened by ``margin`` on the position axes
        (the supervisor box; its margin is a tolerance outside the described box)."""
        lo = list(self.desc.workspace_lo)
        hi = list(self.desc.workspace_hi)
        for i in range(self.d):
            lo[i] -= margin
            hi[i] += margin
        return tuple(lo), tuple(hi)

    def workspace_ok(self, x: np.ndarray) -> bool:
        lo, hi = self.desc.workspace_lo, self.desc.workspace_hi
        return bool(np.all(np.isfinite(x)) and all(a - 1e-12 <= v <= b + 1e-12
                                                    for v, a, b in zip(x, lo, hi, strict=True)))

    def model_bounds(self, dyn_lo: np.ndarray, dyn_hi: np.ndarray) -> dict[str, float]:
        """λ bounds of M over the workspace box corners and the parameter box (sampled)."""
        if self.kind != "xy":
            return super().model_bounds(dyn_lo, dyn_hi)
        return {"lambda_min_M": float(dyn_lo[0]), "lambda_max_M": float(dyn_hi[0]),
                "kappa_c": 0.0, "fv_min": 0.0, "fv_max": 0.0}
