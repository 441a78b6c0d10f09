"""Effects real robots have, on top of the rigid plant: a plant with drive trains.

:class:`EffectsPlant` is a :class:`sim_backend.plant.Plant` (the same ``PlantPort``:
``set_efforts``, ``advance``, ``actuator_positions``/``actuator_tuple``, ``efforts``,
``x``, ``xdot``, ``t``, ``schedule_wrench``) whose efforts pass through a drive train
before they act (docs/simulation/plant-effects.md):

* **the drive's torque loop**: the commanded effort is quantised to ``torque_step`` (N at
  the cable, N·m at a joint; 0: none) and reaches the drum through a first-order lag of
  bandwidth ``torque_bandwidth_hz`` (0: at once), integrated exactly per substep;
* **drive-train friction** at each drum (joint): Coulomb ``drive_coulomb`` (N or N·m),
  smoothed as F_c·tanh(q̇/``friction_velocity``), and viscous ``drive_viscous`` (N·s/m or
  N·m·s/rad), opposing the actuator's motion: a cable's tension is u + F(q̇) (paying out
  pulls against the motor), a joint's torque u − F(q̇);
* **elastic cables** (``cable_ea_n`` > 0, N): each actuator's cable is a spring of stiffness
  EA/L, L the length paid out plus ``cable_extra_length_m`` (drum to first pulley), with
  Kelvin–Voigt damping ``cable_damping_s``·EA/L; tension = max(0, k·stretch + c·stretch
  rate) (a slack cable pushes nothing). The encoders then read the *drum*, not the
  geometric length. With a massless drum (``drum_inertia_kgm2`` 0) the cable is
  quasi-static: it carries the drive's effort (plus friction) and only the encoders see
  the stretch T/k;
* **winch and motor inertia at the drum** (``drum_inertia_kgm2``, kg·m², rotor·gear² +
  drum; needs elastic cables, since with rigid ones it is the platform's inertia): the drum
  is a mass J/r² on the cable's axis, driven by the motor, pulled by the cable, braked by
  the friction;
* **static friction at the end effector** (``static_friction``, N or N·m per task axis):
  −F_s·tanh(Ẋ/``friction_velocity``) as a generalised force (Remark 2's F_s sign(Ẋ));
* **external wrenches** from ``wrench_t_s`` on, summed: a step, a sinusoid of
  ``wrench_frequency_hz``, band-limited noise (white, first-order at
  ``wrench_bandwidth_hz``, of the given standard deviation, seeded; drawn once a control
  period) — each a vector per task axis, () off — and a **payload change**
  (``payload_kg`` added to the platform at ``payload_t_s``).

Holding brakes (:meth:`Plant.command_brakes`): until the first drum holds, the drive
train runs as above (the platform may still move, on the drives' efforts and friction);
from then on the rigid plant's brake model (:mod:`sim_backend.plant`) holds the
platform on the locked cables' geometric lengths, and each locked drum's encoder reads
where the drum stopped. What a held stop does not model here: the cables' stretch under
the changing load while the brakes hold (their stiffness is the brake model's).

Integration: per substep a linearly implicit Euler step of the velocities (every
velocity-dependent force — the friction's slope, the cables' damping — taken implicitly,
so a narrow friction smoothing costs no step size) and a symplectic position update; the
springs are explicit, so the substep is chosen from the stiffest cable
(:func:`auto_substep`). The plant starts in equilibrium with the efforts given as
``initial_efforts`` (the cables pre-stretched by them, the lag at them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector
from sim_backend.plant import Plant, period_substeps


@dataclass(frozen=True)
class PlantEffects:
    """The effects' settings (SI units; see the module docstring). All zero: none."""

    cable_ea_n: float = 0.0
    cable_damping_s: float = 0.0
    cable_extra_length_m: float = 0.0
    drum_inertia_kgm2: float = 0.0
    drum_radius_m: float = 0.03
    drive_coulomb: float = 0.0
    drive_viscous: float = 0.0
    torque_bandwidth_hz: float = 0.0
    torque_step: float = 0.0
    static_friction: float = 0.0
    friction_velocity: float = 1e-3
    wrench_t_s: float = 0.0
    wrench_step: tuple[float, ...] = ()
    wrench_sinusoid: tuple[float, ...] = ()
    wrench_noise: tuple[float, ...] = ()
    wrench_frequency_hz: float = 1.0
    wrench_bandwidth_hz: float = 5.0
    payload_t_s: float = 0.0
    payload_kg: float = 0.0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def any(self) -> bool:
        """True when any effect is on (else the rigid :class:`Plant` is used)."""
        return bool(self.cable_ea_n or self.drum_inertia_kgm2 or self.drive_coulomb
                    or self.drive_viscous or self.torque_bandwidth_hz or self.torque_step
                    or self.static_friction or self.payload_kg
                    or any(self.wrench_step) or any(self.wrench_sinusoid)
                    or any(self.wrench_noise))

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}


def quantise_efforts(u: Vector, step: float, lo: Vector, hi: Vector) -> np.ndarray:
    """The drive's command resolution: ``u`` rounded to multiples of ``step`` (0: as
    given), kept within the ratings [lo, hi]. Input-side, so every plant engine applies
    the same quantiser to the efforts it is sent."""
    out = np.asarray(u, dtype=float)
    if step > 0:
        out = np.clip(np.round(out / step) * step, lo, hi)
    return out


class WrenchSignal:
    """The external wrench the effects ask for, as a function of time (an input to the
    plant, so every plant engine is driven by the same signal): from ``wrench_t_s`` on,
    the step, the sinusoid sin(2π f (t − t_s)) and band-limited white noise (first order
    at ``wrench_bandwidth_hz``, of the given standard deviation, drawn from the seeded
    generator once per call, i.e. once a control period), each a vector per task axis."""

    def __init__(self, effects: PlantEffects, n: int) -> None:
        self.effects = effects
        self.n = n
        self._rng = np.random.default_rng([int(effects.seed), 25])
        self._noise = np.zeros(n)

    @property
    def any(self) -> bool:
        e = self.effects
        return bool(any(e.wrench_step) or any(e.wrench_sinusoid) or any(e.wrench_noise))

    def add_to(self, w: np.ndarray, t: float, dt: float) -> np.ndarray:
        """``w`` plus the wrench at time t for a period of dt (s); w itself before t_s."""
        e = self.effects
        if t < e.wrench_t_s - 1e-12:
            return w
        if e.wrench_step:
            w += np.asarray(e.wrench_step)
        if e.wrench_sinusoid:
            w += np.asarray(e.wrench_sinusoid) * math.sin(
                2.0 * math.pi * e.wrench_frequency_hz * (t - e.wrench_t_s))
        if e.wrench_noise:
            a = math.exp(-2.0 * math.pi * e.wrench_bandwidth_hz * dt)
            self._noise = a * self._noise + math.sqrt(1.0 - a * a) * np.asarray(
                e.wrench_noise) * self._rng.standard_normal(self.n)
            w += self._noise
        return w


def _jq(ik: Any, x: tuple[float, ...], q: tuple[float, ...], eps: float = 1e-7) -> np.ndarray:
    """∂q/∂X (m × n) by forward differences of the inverse kinematics."""
    n = len(x)
    out = np.empty((len(q), n))
    q0 = np.asarray(q)
    for j in range(n):
        xp = list(x)
        xp[j] += eps
        out[:, j] = (np.asarray(ik(*xp)) - q0) / eps
    return out


def auto_substep(robot: RobotModel, params: ParameterSet, x0: Vector, eff: PlantEffects,
                 requested_s: float) -> float:
    """The integration step: ``requested_s``, or finer where the stiffest cable needs it.

    Symplectic Euler is stable below 2/ω; the step is kept below 0.2/ω of the fastest
    mode, ω² = k_max (Σ_j |∂q_j/∂X|² / λ_min(M) + r²/J), k_max = EA over the shortest cable
    at the homing pose (the velocity terms are implicit and need no bound).
    """
    h = float(requested_s)
    if eff.cable_ea_n <= 0 or robot.actuator_kind != "cable":
        return h
    plant = Plant(robot, params, x0)
    q = plant.actuator_tuple()
    jq = _jq(lambda *x: plant_ik(plant, x), tuple(plant.x), q)
    lmin = _lambda_min(robot, params, np.asarray(plant.x))
    k_max = eff.cable_ea_n / (min(q) + eff.cable_extra_length_m)
    w2 = k_max * float(np.sum(jq * jq)) / lmin
    if eff.drum_inertia_kgm2 > 0:
        w2 += k_max * eff.drum_radius_m ** 2 / eff.drum_inertia_kgm2
    return min(h, 0.2 / math.sqrt(w2))


def plant_ik(plant: Plant, x: tuple[float, ...]) -> tuple[float, ...]:
    """Actuator positions of ``plant``'s model at ``x`` (scalar path when offered)."""
    if plant._ik is not None:
        return tuple(plant._ik(*x))
    return tuple(float(v) for v in plant.robot.actuator_positions(np.asarray(x), plant.params))


def _mass_matrix(robot: RobotModel, params: ParameterSet, x: np.ndarray) -> np.ndarray:
    mm = getattr(robot, "mass_matrix", None)
    if mm is None:  # the Kamal-ol-molk: M = m I
        return float(params.dyn[0]) * np.eye(robot.n)
    try:
        return np.asarray(mm(x, params), dtype=float)
    except (TypeError, AttributeError, IndexError, ValueError):
        return np.asarray(mm(x, params.dyn), dtype=float)


def _lambda_min(robot: RobotModel, params: ParameterSet, x: np.ndarray) -> float:
    return float(max(np.min(np.linalg.eigvalsh(_mass_matrix(robot, params, x))), 1e-9))


class EffectsPlant(Plant):
    """The plant with the drive-train and platform effects of the module docstring.

    Args:
        robot, params, x0, xdot0, substep_s: as :class:`Plant` (``substep_s`` is used as
            given: pass :func:`auto_substep`'s).
        effects: the settings.
        initial_efforts: the efforts the plant is in equilibrium with at the start
            (the cables' pre-stretch and the torque lag's state); None: zero.
    """

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Vector,
                 effects: PlantEffects, xdot0: Vector | None = None, substep_s: float = 5e-4,
                 initial_efforts: Vector | None = None) -> None:
        super().__init__(robot, params, x0, xdot0, substep_s)
        e = effects
        self.effects = e
        self.cable = robot.actuator_kind == "cable"
        if (e.cable_ea_n > 0 or e.drum_inertia_kgm2 > 0) and not self.cable:
            raise ValueError(f"plant.cable_ea_n / plant.drum_inertia_kgm2 are for cable robots; "
                             f"{robot.name} has revolute joints (use drive_coulomb, "
                             "drive_viscous, torque_bandwidth_hz for its joints)")
        if e.drum_inertia_kgm2 > 0 and e.cable_ea_n <= 0:
            raise ValueError("plant.drum_inertia_kgm2 > 0 needs elastic cables (plant.cable_ea_n "
                             "> 0): with rigid cables the drum's inertia is the platform's")
        self.elastic = e.cable_ea_n > 0
        self.m_drum = e.drum_inertia_kgm2 / e.drum_radius_m ** 2 if e.drum_inertia_kgm2 else 0.0
        m = robot.m
        u0 = np.zeros(m) if initial_efforts is None else np.asarray(initial_efforts, dtype=float)
        u0 = np.clip(u0, self._lo, self._hi)
        self._u = tuple(float(v) for v in u0)
        self._um = u0.copy()  # the effort the motor applies (after the lag)
        self._cmd = u0.copy()  # the quantised command
        q = np.asarray(self.actuator_tuple_geometric())
        self._qm = q.copy()
        if self.elastic:  # pre-stretched: EA/(q_m + extra)·(q − q_m) = u0
            ea, extra = e.cable_ea_n, e.cable_extra_length_m
            self._qm = (q - u0 * extra / ea) / (1.0 + u0 / ea)
        self._vm = np.zeros(m)
        self._tension = u0.copy()
        self._signal = WrenchSignal(e, robot.n)
        self._payload_done = not e.payload_kg
        self._mm_cache: tuple[float, np.ndarray] | None = None

    # the drive train ------------------------------------------------------------
    def _k(self, qm: np.ndarray) -> np.ndarray:
        return self.effects.cable_ea_n / (np.asarray(qm) + self.effects.cable_extra_length_m)

    def set_efforts(self, efforts: Vector) -> None:
        """The drive's command: clipped to the ratings, quantised, then lagged."""
        super().set_efforts(efforts)
        self._cmd = quantise_efforts(self._u, self.effects.torque_step, self._lo, self._hi)

    def schedule_wrench(self, t_s: float, wrench: Vector) -> None:
        """As :meth:`Plant.schedule_wrench`: a step wrench from t_s on."""
        self._wext_at = (float(t_s), np.asarray(wrench, dtype=float))

    def _wrench(self, t: float, dt: float) -> np.ndarray:
        w = np.zeros(self.n)
        if self._wext_at is not None and t >= self._wext_at[0] - 1e-12:
            w += self._wext_at[1]
        return self._signal.add_to(w, t, dt)

    def _apply_payload(self) -> None:
        e = self.effects
        dyn = np.asarray(self.params.dyn, dtype=float)
        mass = float(dyn[0]) + e.payload_kg
        dp = getattr(self.robot, "_dyn_params", None)
        if self.robot.name == "kamal":
            new = np.array([mass])
        elif dp is not None:
            new = dyn + (np.asarray(dp(mass)) - np.asarray(dp(float(dyn[0]))))
        else:
            raise ValueError(f"plant.payload_kg is not modelled for {self.robot.name}")
        self.params = ParameterSet(np.asarray(self.params.kin), new)
        fn = getattr(self.robot, "accel_function", None)
        self._accel = fn(self.params) if fn is not None else Plant._make_accel(self)
        self._verlet = None
        self._mm_cache = None
        self._payload_done = True

    # holding brakes: Plant.advance runs the rigid plant's brake model (sim_backend.plant)
    # while a brake is commanded closed, with this drive-train integration
    # (_advance_unbraked) until the first drum holds --------------------------------
    def _lock_length(self, i: int) -> float:
        """A holding brake locks the drum: the geometric length of its cable is what the
        rigid brake model holds, and the drum's own state stops where it is (its
        encoder then reads a constant)."""
        self._vm[i] = 0.0
        return float(self.actuator_tuple_geometric()[i])

    def _advance_unbraked(self, dt_s: float) -> None:
        """Integrate over dt_s with the held command and the drive train's effects."""
        e = self.effects
        if not self._payload_done and self.t >= e.payload_t_s - 1e-12:
            self._apply_payload()
        if dt_s != self._steps_for[0]:
            self._steps_for = period_substeps(dt_s, self.substep_s)
        _, steps, h = self._steps_for
        w_ext = self._wrench(self.t, dt_s)
        lag = (1.0 - math.exp(-2.0 * math.pi * e.torque_bandwidth_hz * h)
               if e.torque_bandwidth_hz > 0 else 1.0)
        x = np.asarray(self.x, dtype=float)
        if self._mm_cache is None or abs(self._mm_cache[0] - self.t) > 0.05:
            self._mm_cache = (self.t, _mass_matrix(self.robot, self.params, x))
        mass = self._mm_cache[1]
        if self.n == 2:
            m2 = (float(mass[0, 0]), float(mass[0, 1]), float(mass[1, 0]), float(mass[1, 1]))
            w2 = (float(w_ext[0]), float(w_ext[1]))
            self._cmd_l = [float(v) for v in self._cmd]
            self._um_l = [float(v) for v in self._um]
            self._qm_l = [float(v) for v in self._qm]
            self._vm_l = [float(v) for v in self._vm]
            for _ in range(steps):
                self._substep2(h, lag, w2, m2)
            self._um = np.array(self._um_l)
            self._qm = np.array(self._qm_l)
            self._vm = np.array(self._vm_l)
        else:
            for _ in range(steps):
                self._substep(h, lag, w_ext, mass)
        self.t += dt_s

    def _substep2(self, h: float, lag: float, w_ext: tuple[float, float],
                  mass: tuple[float, float, float, float]) -> None:
        """:meth:`_substep` for two task coordinates in scalar arithmetic (the same
        equations; the Kamal-ol-molk and the ARAS-Diamond: ~10x fewer µs than numpy's)."""
        e = self.effects
        tanh = math.tanh
        m = self.robot.m
        cmd = self._cmd_l
        um = self._um_l
        if lag == 1.0:
            um = list(cmd)
        else:
            um = [a + (b - a) * lag for a, b in zip(um, cmd, strict=True)]
        self._um_l = um
        x0, x1 = self.x
        v0, v1 = self.xdot
        ik = self._ik if self._ik is not None else (lambda *xx: plant_ik(self, xx))
        q = ik(x0, x1)
        eps = 1e-7
        qa = ik(x0 + eps, x1)
        qb = ik(x0, x1 + eps)
        ja = [(qa[j] - q[j]) / eps for j in range(m)]
        jb = [(qb[j] - q[j]) / eps for j in range(m)]
        qd = [ja[j] * v0 + jb[j] * v1 for j in range(m)]
        ve = e.friction_velocity if e.friction_velocity > 1e-9 else 1e-9
        fc, fv = e.drive_coulomb, e.drive_viscous
        efforts = [0.0] * m
        dpl = [0.0] * m
        taut = [False] * m
        cs = [0.0] * m
        if self.elastic and self.m_drum > 0:
            ea, extra, tau_d = e.cable_ea_n, e.cable_extra_length_m, e.cable_damping_s
            qm, vm = self._qm_l, self._vm_l
            for j in range(m):
                k = ea / (qm[j] + extra)
                c = tau_d * k
                cs[j] = c
                t_raw = k * (q[j] - qm[j]) + c * (qd[j] - vm[j])
                if t_raw > 0.0:
                    efforts[j] = t_raw
                    dpl[j] = c
                    taut[j] = True
        else:
            sign = -1.0 if self.cable else 1.0
            for j in range(m):
                th = tanh(qd[j] / ve) if fc else 0.0
                u = um[j] - sign * (fc * th + fv * qd[j])
                d = fc / ve * (1.0 - th * th) + fv
                if self.cable and u < 0.0:
                    u, d = 0.0, 0.0
                efforts[j] = u
                dpl[j] = d
        a0, a1 = self._accel(x0, x1, v0, v1, *efforts)
        g0, g1 = w_ext
        ds0 = ds1 = 0.0
        if e.static_friction:
            fs = e.static_friction
            t0, t1 = tanh(v0 / ve), tanh(v1 / ve)
            g0 -= fs * t0
            g1 -= fs * t1
            ds0 = fs / ve * (1.0 - t0 * t0)
            ds1 = fs / ve * (1.0 - t1 * t1)
        m00, m01, m10, m11 = mass
        if g0 or g1:  # + M⁻¹ g
            det = m00 * m11 - m01 * m10
            a0 += (m11 * g0 - m01 * g1) / det
            a1 += (m00 * g1 - m10 * g0) / det
        # (M + h(J_qᵀ D J_q + D_s)) Δv = h M a
        b00 = b01 = b11 = 0.0
        for j in range(m):
            dj, aj, bj = dpl[j], ja[j], jb[j]
            b00 += dj * aj * aj
            b01 += dj * aj * bj
            b11 += dj * bj * bj
        l00 = m00 + h * (b00 + ds0)
        l01 = m01 + h * b01
        l10 = m10 + h * b01
        l11 = m11 + h * (b11 + ds1)
        r0 = h * (m00 * a0 + m01 * a1)
        r1 = h * (m10 * a0 + m11 * a1)
        det = l00 * l11 - l01 * l10
        v0 += (l11 * r0 - l01 * r1) / det
        v1 += (l00 * r1 - l10 * r0) / det
        x0 += h * v0
        x1 += h * v1
        if not math.isfinite(x0 + x1):
            raise ValueError(f"the plant's state is not finite at t={self.t:.4f} s; the "
                             f"substep {h:g} s is too coarse")
        self.x = (x0, x1)
        self.xdot = (v0, v1)
        self._tension = efforts  # type: ignore[assignment]
        if self.elastic and self.m_drum > 0:
            md = self.m_drum
            qm, vm = self._qm_l, self._vm_l
            nq, nv = [0.0] * m, [0.0] * m
            for j in range(m):
                vj = vm[j]
                thm = tanh(vj / ve) if fc else 0.0
                force = efforts[j] - um[j] - (fc * thm + fv * vj)
                slope = fc / ve * (1.0 - thm * thm) + fv + (cs[j] if taut[j] else 0.0)
                vj += h * force / (md + h * slope)
                nv[j] = vj
                nq[j] = qm[j] + h * vj
            self._qm_l, self._vm_l = nq, nv

    def _actuator_jacobian(self, xt: tuple[float, ...]) -> np.ndarray:
        """∂q/∂X (m × n) at ``xt``: a cable robot's own wrench matrix, −Jᵀ(X; θ_k)ᵀ with
        the plant's true parameters (analytic, in the task coordinates' own rates: it
        equals the forward difference of the inverse kinematics to 1e-7 on planar4 and
        spatial8, at a seventh of the cost for six axes), else that forward difference."""
        wm = getattr(self.robot, "wrench_matrix", None)
        if wm is not None and self.cable:
            return -np.asarray(wm(np.asarray(xt, dtype=float), self.params), dtype=float).T
        return _jq(lambda *xx: plant_ik(self, xx), xt, plant_ik(self, xt))

    def _substep(self, h: float, lag: float, w_ext: np.ndarray, mass: np.ndarray) -> None:
        e = self.effects
        self._um = np.asarray(self._um) + (np.asarray(self._cmd) - np.asarray(self._um)) * lag
        self._qm = np.asarray(self._qm, dtype=float)
        self._vm = np.asarray(self._vm, dtype=float)
        xt = tuple(self.x)
        v = np.asarray(self.xdot, dtype=float)
        jq = self._actuator_jacobian(xt)
        qd = jq @ v
        ve = max(e.friction_velocity, 1e-9)
        fc, fv = e.drive_coulomb, e.drive_viscous
        sign = -1.0 if self.cable else 1.0  # the effort's own positive motion: −q̇ for a cable
        if self.elastic and self.m_drum > 0:
            qa = np.asarray(plant_ik(self, xt))
            k = self._k(self._qm)
            c = e.cable_damping_s * k
            t_raw = k * (qa - self._qm) + c * (qd - self._vm)
            taut = t_raw > 0.0
            tension = np.where(taut, t_raw, 0.0)
            d_plat = np.where(taut, c, 0.0)  # ∂T/∂q̇ seen by the platform
            efforts = tension
        else:
            th = np.tanh(qd / ve) if fc else np.zeros_like(qd)
            fr = fc * th + fv * qd
            efforts = self._um - sign * fr
            d_plat = (fc / ve * (1.0 - th * th) + fv) * np.ones_like(qd)
            if self.cable:
                slack = efforts < 0.0
                efforts = np.where(slack, 0.0, efforts)
                d_plat = np.where(slack, 0.0, d_plat)
        acc = np.asarray(self._accel(*xt, *v, *efforts), dtype=float)
        gen = w_ext.copy()
        d_sf = 0.0
        if e.static_friction:
            ths = np.tanh(v / ve)
            gen -= e.static_friction * ths
            d_sf = e.static_friction / ve * (1.0 - ths * ths)
        if gen.any():
            acc = acc + np.linalg.solve(mass, gen)
        # linearly implicit in the velocity: (M + h(J_qᵀ D J_q + D_s)) Δv = h M a
        lhs = mass + h * (jq.T @ (d_plat[:, None] * jq) + np.diag(np.broadcast_to(d_sf, v.shape)))
        dv = np.linalg.solve(lhs, h * (mass @ acc))
        v_new = v + dv
        x_new = np.asarray(xt) + h * v_new
        if not np.all(np.isfinite(x_new)):
            raise ValueError(f"the plant's state is not finite at t={self.t:.4f} s "
                             f"(X={x_new.tolist()}); the substep {h:g} s is too coarse")
        self.x = tuple(float(a) for a in x_new)
        self.xdot = tuple(float(a) for a in v_new)
        self._tension = efforts
        if self.elastic and self.m_drum > 0:
            # the drum: m_d v̇ = T − u_m − F(v_m), implicit in v_m (damping and friction)
            thm = np.tanh(self._vm / ve) if fc else np.zeros_like(self._vm)
            force = efforts - self._um - (fc * thm + fv * self._vm)
            slope = fc / ve * (1.0 - thm * thm) + fv + np.where(taut, c, 0.0)
            self._vm = self._vm + h * force / (self.m_drum + h * slope)
            self._qm = self._qm + h * self._vm

    # what the sensors see ------------------------------------------------------------
    def actuator_tuple_geometric(self) -> tuple[float, ...]:
        """The cables' (joints') geometric positions at the platform's pose."""
        return Plant.actuator_tuple(self)

    def actuator_tuple(self) -> tuple[float, ...]:
        """What the encoders read: the drum's paid-out length with elastic cables (the
        geometric length less the stretch), else the geometric position."""
        if getattr(self, "elastic", False):
            if self.m_drum > 0:
                return tuple(float(v) for v in self._qm)
            # a massless drum: quasi-static, the drum stands the cable's stretch T/k back
            q = np.asarray(self.actuator_tuple_geometric())
            return tuple(float(v) for v in q - np.asarray(self._tension) / self._k(q))
        return Plant.actuator_tuple(self)

    def actuator_positions(self) -> np.ndarray:
        return np.asarray(self.actuator_tuple())

    @property
    def efforts(self) -> tuple[float, ...]:
        """The efforts the drives apply now (after quantisation and the lag)."""
        return tuple(float(v) for v in self._um)

    @property
    def tensions(self) -> tuple[float, ...]:
        """The cables' tensions (joints' net torques) acting on the platform now."""
        return tuple(float(v) for v in self._tension)


def make_plant(robot: RobotModel, params: ParameterSet, x0: Vector, substep_s: float,
               effects: PlantEffects | None = None,
               initial_efforts: Vector | None = None) -> Plant:
    """The rigid :class:`Plant` when no effect is on (today's plant, bit for bit), else an
    :class:`EffectsPlant` at :func:`auto_substep`'s step."""
    if effects is None or not effects.any:
        return Plant(robot, params, x0, substep_s=substep_s)
    h = auto_substep(robot, params, x0, effects, substep_s)
    return EffectsPlant(robot, params, x0, effects, substep_s=h, initial_efforts=initial_efforts)
