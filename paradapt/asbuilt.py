"""The robot as built: the simulated robot's deviation from its description.

A real robot is never its drawing. This module draws (per seed) or takes exactly the
simulated plant's true parameters from the robot's nominal ones and the scenario's
``as_built`` section, and measures the encoders' home lengths the way a lab does (with an
error, ``sensors.home_error_m``), so that nothing the controller is given is the plant's
truth (docs/simulation/robot-as-built.md):

* ``as_built.mode``: ``drawn`` (each quantity true = nominal·(1 + U(−tol, tol)), the
  tolerances below, drawn from the scenario's seed), ``exact`` (the fractions of
  ``as_built.deviation``, every other quantity as described) or ``none`` (truth = the
  description: the simulator agrees with the model by construction).
* ``as_built.kinematic`` / ``.dynamic``: tolerances as fractions of the nominal value
  (Kamal-ol-molk c, d and m; ARAS-Diamond cot α and its 38 dynamic parameters); described
  robots: ``kinematic`` is unused, their geometry deviates by ``anchors_mm`` (each anchor
  coordinate, mm: a named parameter once for every anchor it names, so a shared coordinate
  stays shared) and ``attachments_mm`` (each platform attachment coordinate), and
  ``dynamic`` scales the mass and the inertia.
* ``sensors.home_lengths``: ``measured`` (the true home lengths plus a seeded normal error of
  standard deviation ``sensors.home_error_m`` per actuator, m or rad), ``nominal`` (taken from
  the nominal model at the homing pose, as a lab that did not measure them) or ``exact``.

A described robot's file may give a parameter a ``true`` value: that is its own as-built
value, and a drawn deviation is added on top of it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from control.robots.base import ParameterSet, RobotModel

#: as_built.mode choices (see the module docstring)
MODES = ("drawn", "exact", "none")
#: sensors.home_lengths choices
HOME_LENGTHS = ("measured", "nominal", "exact")
#: the section's keys and the values an older scenario file that lacks it gets (no
#: deviation: such a file reruns as it was recorded)
DEFAULTS: dict[str, Any] = {"mode": "none", "kinematic": 0.0, "dynamic": 0.0,
                            "anchors_mm": 0.0, "attachments_mm": 0.0, "deviation": {}}
#: sensors keys of the home-length measurement, with the values a file lacking them gets
SENSOR_DEFAULTS: dict[str, Any] = {"home_lengths": "exact", "home_error_m": 0.0}
#: tolerance ranges: key -> (min, max, unit)
RANGES: dict[str, tuple[float, float, str]] = {
    "as_built.kinematic": (0.0, 0.2, "fraction of the nominal value"),
    "as_built.dynamic": (0.0, 0.5, "fraction of the nominal value"),
    "as_built.anchors_mm": (0.0, 200.0, "mm"),
    "as_built.attachments_mm": (0.0, 50.0, "mm"),
    "sensors.home_error_m": (0.0, 0.05, "m (or rad) standard deviation"),
}
#: salt of the deviation's random stream (the seed's other streams are the plant's, the
#: camera's [seed, 1]; these are their own)
_SALT_DEVIATION = 21
_SALT_HOME = 22


@dataclass
class AsBuilt:
    """The simulated robot as built.

    Attributes:
        plant_robot: the model the plant integrates (the controller's own model for the
            Kamal-ol-molk and the ARAS-Diamond, whose deviation is all in ``true``; a
            described robot with moved anchors and attachments is another model).
        true: the plant's parameters (in ``plant_robot``'s terms; for described robots
            also the values of the controller's named parameters).
        deviation: parameter name -> true/nominal − 1 (None where the nominal is 0).
        home_true_m: the actuators' true positions at the homing pose (m or rad).
        home_measured_m: the home positions the encoders are homed to.
        detail: what else was drawn (anchor and attachment offsets, m), for ``run.json``.
    """

    plant_robot: RobotModel
    true: ParameterSet
    deviation: dict[str, float | None]
    home_true_m: np.ndarray
    home_measured_m: np.ndarray
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def home_errors_m(self) -> list[float]:
        """Measured − true home position per actuator (m or rad)."""
        return [float(v) for v in self.home_measured_m - self.home_true_m]


def check_section(sec: Any, sensors: dict[str, Any]) -> None:
    """Refuse a bad ``as_built`` section or home-length sensor keys (ValueError naming the
    key and what is allowed)."""
    if not isinstance(sec, dict):
        raise ValueError(f"as_built={sec!r} must be a section with keys {sorted(DEFAULTS)}")
    if sec["mode"] not in MODES:
        raise ValueError(f"as_built.mode={sec['mode']!r} not allowed; allowed: {', '.join(MODES)}")
    for key, (lo, hi, unit) in RANGES.items():
        part, name = key.split(".")
        val = (sec if part == "as_built" else sensors)[name]
        if isinstance(val, bool) or not isinstance(val, int | float) or not (
                math.isfinite(val) and lo <= val <= hi):
            raise ValueError(f"{key}={val!r} out of range: allowed [{lo:g}, {hi:g}] {unit}")
    dev = sec["deviation"]
    if not isinstance(dev, dict):
        raise ValueError(f"as_built.deviation={dev!r} must be a mapping parameter -> fraction")
    for k, v in dev.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not -0.5 <= v <= 0.5:
            raise ValueError(f"as_built.deviation.{k}={v!r} out of range: allowed [-0.5, 0.5] "
                             "(true/nominal − 1; described robots' anchors: fraction of the "
                             "frame size)")
    if sensors["home_lengths"] not in HOME_LENGTHS:
        raise ValueError(f"sensors.home_lengths={sensors['home_lengths']!r} not allowed; "
                         f"allowed: {', '.join(HOME_LENGTHS)}")


def draw(robot: RobotModel, sec: dict[str, Any], sensors: dict[str, Any], seed: int,
         x_home: np.ndarray) -> AsBuilt:
    """The plant as built for a scenario (see the module docstring).

    Raises:
        ValueError: ``as_built.deviation`` names a parameter the robot does not have.
    """
    mode = sec["mode"]
    rng = np.random.default_rng([int(seed), _SALT_DEVIATION])
    nominal = robot.nominal_parameters()
    names = list(robot.kin_names) + list(robot.dyn_names)
    exact = dict(sec["deviation"]) if mode == "exact" else {}
    unknown = sorted(set(exact) - set(names))
    if unknown:
        raise ValueError(f"as_built.deviation names unknown parameter(s) {unknown}; "
                         f"{robot.name} has {names}")
    desc = getattr(robot, "desc", None)
    if desc is not None:
        plant, true, detail = _described(robot, sec, mode, exact, rng)
    else:
        base = robot.true_parameters()
        nk, nd = len(base.kin), len(base.dyn)
        if mode == "drawn":
            fk = rng.uniform(-1.0, 1.0, nk) * float(sec["kinematic"])
            fd = rng.uniform(-1.0, 1.0, nd) * float(sec["dynamic"])
        else:
            fk = np.array([exact.get(k, 0.0) for k in robot.kin_names], dtype=float)
            fd = np.array([exact.get(k, 0.0) for k in robot.dyn_names], dtype=float)
        true = ParameterSet(base.kin * (1.0 + fk), base.dyn * (1.0 + fd))
        plant = _registered_plant(robot, true)
        detail = {}
    dev = {}
    for name, t, n in zip(names, [*true.kin, *true.dyn][:len(names)],
                          [*nominal.kin, *nominal.dyn], strict=True):
        dev[name] = None if n == 0 else float(t / n - 1.0)
    q_true = np.asarray(plant.actuator_positions(np.asarray(x_home, dtype=float),
                                                 plant.true_parameters()
                                                 if desc is not None else true), dtype=float)
    how = sensors["home_lengths"]
    if how == "measured":
        err = np.random.default_rng([int(seed), _SALT_HOME]).standard_normal(len(q_true))
        q_meas = q_true + err * float(sensors["home_error_m"])
    elif how == "nominal":
        q_meas = np.asarray(robot.actuator_positions(np.asarray(x_home, dtype=float), nominal),
                            dtype=float)
    else:
        q_meas = q_true.copy()
    detail["home_lengths"] = how
    return AsBuilt(plant, true, dev, q_true, q_meas, detail)


def _registered_plant(robot: RobotModel, true: ParameterSet) -> RobotModel:
    """The plant model of a registered robot: the Kamal-ol-molk takes its frame size and
    mass as constructor arguments (its closures read them from the set anyway); the
    ARAS-Diamond reads α and its dynamics from the set."""
    from control.robots.kamal import KamalOlMolk

    if isinstance(robot, KamalOlMolk):
        return KamalOlMolk(float(true.kin[0]), float(true.kin[1]), float(true.dyn[0]),
                           margin_m=robot.margin_m)
    return robot


def _described(robot: Any, sec: dict[str, Any], mode: str, exact: dict[str, float],
               rng: np.random.Generator) -> tuple[RobotModel, ParameterSet, dict[str, Any]]:
    """A described robot as built: every anchor coordinate moved (a named parameter once),
    every attachment moved, the mass and inertia scaled; all anchors numeric in the plant's
    description, so the plant needs no parameter."""
    from control.robots.described import DescribedCableRobot, KinParam

    desc = robot.desc
    base_true = robot.true_parameters()
    scale = np.asarray(robot.error_scale, dtype=float)
    nk = len(robot.kin_names)
    tol_a = float(sec["anchors_mm"]) * 1e-3 if mode == "drawn" else 0.0
    tol_b = float(sec["attachments_mm"]) * 1e-3 if mode == "drawn" else 0.0
    # named parameters: one offset each (drawn, or the exact fraction of its scale)
    if mode == "drawn":
        off_k = rng.uniform(-1.0, 1.0, nk) * tol_a
    else:
        off_k = np.array([exact.get(k, 0.0) * scale[i] for i, k in enumerate(robot.kin_names)])
    kin_true = base_true.kin + off_k
    index = {p.name: i for i, p in enumerate(desc.params)}
    cables = []
    anchor_off, attach_off = [], []
    for cab in desc.cables:
        a, da = [], []
        for v in cab.anchor:
            if isinstance(v, str):
                a.append(float(kin_true[index[v]]))
                da.append(float(off_k[index[v]]))
            else:
                o = float(rng.uniform(-tol_a, tol_a)) if tol_a else 0.0
                a.append(float(v) + o)
                da.append(o)
        db = [float(rng.uniform(-tol_b, tol_b)) if tol_b else 0.0 for _ in cab.attachment]
        b = [float(v) + o for v, o in zip(cab.attachment, db, strict=True)]
        cables.append(dataclasses.replace(cab, anchor=tuple(a), attachment=tuple(b)))
        anchor_off.append(da)
        attach_off.append(db)
    if mode == "drawn":
        f_mass, f_inertia = (float(v) for v in rng.uniform(-1.0, 1.0, 2) * float(sec["dynamic"]))
    else:
        f_mass = float(exact.get("m", 0.0))
        f_inertia = 0.0
    true_mass = float(desc.extra.get("true_mass_kg", desc.mass_kg)) * (1.0 + f_mass)
    params = tuple(KinParam(p.name, p.nominal, float(kin_true[i]))
                   for i, p in enumerate(desc.params))
    plant_desc = dataclasses.replace(
        desc, cables=tuple(cables), params=params, mass_kg=true_mass,
        inertia_kgm2=tuple(float(v) * (1.0 + f_inertia) for v in desc.inertia_kgm2),
        extra={k: v for k, v in desc.extra.items() if k != "true_mass_kg"})
    plant = DescribedCableRobot(plant_desc)
    dyn_true = plant.true_parameters().dyn
    if mode == "exact":  # an exact dynamic fraction of any other entry (m·c, I) as given
        dyn_true = dyn_true.copy()
        for j, name in enumerate(robot.dyn_names):
            if name != "m" and name in exact:
                dyn_true[j] = base_true.dyn[j] + exact[name] * scale[nk + j]
        plant = _with_dyn(plant, dyn_true)
    true = ParameterSet(kin_true, dyn_true)
    detail = {"anchor_offsets_m": anchor_off, "attachment_offsets_m": attach_off,
              "mass_kg": true_mass}
    return plant, true, detail


def _with_dyn(plant: Any, dyn: np.ndarray) -> Any:
    """``plant`` whose true dynamic parameters are ``dyn`` (exact deviations of m·c, I)."""
    plant._true = ParameterSet(plant._true.kin, np.asarray(dyn, dtype=float))
    return plant


def plant_parameters(ab: AsBuilt) -> ParameterSet:
    """The parameter set to integrate ``ab.plant_robot`` with."""
    desc = getattr(ab.plant_robot, "desc", None)
    return ab.plant_robot.true_parameters() if desc is not None else ab.true
