"""The scenario's ``friction`` section: the friction terms of the laws named ``*_friction``
(docs/paper/friction.md).

``theorem1_friction``, ``remark1_friction`` and ``nominal_friction`` are Theorem 1, Remark 1
and the non-adaptive law (7) with the terms this section turns on, using the gain preset of
the law they extend; the plain names never carry them (so ``paradapt compare`` lists
Theorem 1 with and without them, and the default law's 1 kHz path is unchanged).

Every value is in absolute units: N and N·s/m at a cable (N·m and N·m·s/rad at a joint),
kg of reflected inertia at a cable (J/r² of the drum; kg·m² at a joint). The nominal
values are the hardware's (a datasheet or an identification; 0 when unknown), one number
for every actuator (task axis) or a list with one per actuator in actuator order (task
axis for ``static_nominal``): each estimate starts at its own, and its projection box is
that nominal ± the box half-width, cut at 0 below (friction and inertia are not
negative). The widths and gains are one number for every actuator.
"""

from __future__ import annotations

from typing import Any

from control.friction import RATES, FrictionTerms
from control.laws import FRICTION_LAWS

#: the section's keys and defaults
DEFAULTS: dict[str, Any] = {
    "drive": True,
    "inertia": False,
    "static": False,
    "rate": "desired",
    "width": 2.0e-3,
    "static_width": 2.0e-3,
    "coulomb_nominal": 0.0,
    "viscous_nominal": 0.0,
    "inertia_nominal": 0.0,
    "static_nominal": 0.0,
    "coulomb_box": 10.0,
    "viscous_box": 20.0,
    "inertia_box": 5.0,
    "static_box": 2.0,
    "gamma_coulomb": 10.0,
    "gamma_viscous": 100.0,
    "gamma_inertia": 5.0,
    "gamma_static": 50.0,
    "gradient_filter_s": 0.0,
    "boost": 1.0,
    "boost_level": 1.0e-3,
    "boost_time_s": 0.5,
    "ls_rate": 0.0,
    "ls_norm": 0.0,
    "ls_forget_per_s": 0.0,
    "ls_floor": 0.1,
    "ls_ceiling": 1.0,
    "ls_initial": 1.0,
}
#: numeric keys -> (min, max, unit); joined into :data:`paradapt.scenario.RANGES`
RANGES: dict[str, tuple[float, float, str]] = {
    "friction.width": (1e-6, 1.0, "m/s at a cable (rad/s at a joint): ε of the actuators' "
                                  "smoothed sign tanh(v/ε)"),
    "friction.static_width": (1e-6, 1.0, "m/s (rad/s): ε of the task axes' smoothed sign"),
    "friction.coulomb_nominal": (0.0, 1e4, "N at a cable (N·m at a joint): one number for "
                                           "every actuator, or a list of one per actuator"),
    "friction.viscous_nominal": (0.0, 1e5, "N·s/m at a cable (N·m·s/rad at a joint): a number "
                                           "or a list of one per actuator"),
    "friction.inertia_nominal": (0.0, 1e4, "kg at a cable (J/r²; kg·m² at a joint): a number "
                                           "or a list of one per actuator"),
    "friction.static_nominal": (0.0, 1e4, "N (N·m) per task axis: a number or a list of one "
                                          "per axis"),
    "friction.coulomb_box": (0.0, 1e4, "N (N·m): box half-width about the nominal value"),
    "friction.viscous_box": (0.0, 1e5, "N·s/m (N·m·s/rad): box half-width"),
    "friction.inertia_box": (0.0, 1e4, "kg (kg·m²): box half-width"),
    "friction.static_box": (0.0, 1e4, "N (N·m): box half-width"),
    "friction.gamma_coulomb": (0.0, 1e6, "adaptation gain, >= 0 (0: held at nominal)"),
    "friction.gamma_viscous": (0.0, 1e6, "adaptation gain, >= 0"),
    "friction.gamma_inertia": (0.0, 1e6, "adaptation gain, >= 0"),
    "friction.gamma_static": (0.0, 1e6, "adaptation gain, >= 0"),
    "friction.gradient_filter_s": (0.0, 10.0, "s: first-order low-pass of Ĵ s in the "
                                              "adaptation; 0: off"),
    "friction.boost": (1.0, 1e4, "error-scheduled gain: multiplier reached at large error; 1: off"),
    "friction.boost_level": (1e-9, 10.0, "m/s (rad/s): RMS of the filtered Ĵ s at which the "
                                         "boost is half-way"),
    "friction.boost_time_s": (1e-3, 100.0, "s: averaging time of that RMS"),
    "friction.ls_rate": (0.0, 1e6, "kappa of the per-actuator 2x2 least-squares gain on the "
                                   "Coulomb and viscous estimates (its Q shrinks along the "
                                   "excited direction at this rate); 0: off (the gradient law)"),
    "friction.ls_norm": (0.0, 1e6, "nu of that gain's normalisation 1 + nu phi^T Q phi; 0: none"),
    "friction.ls_forget_per_s": (0.0, 1e3, "1/s: that gain's forgetting (Q grows at this rate)"),
    "friction.ls_floor": (1e-6, 1e6, "lowest eigenvalue of Q (x the base gains)"),
    "friction.ls_ceiling": (1e-6, 1e6, "highest eigenvalue of Q (x the base gains)"),
    "friction.ls_initial": (1e-6, 1e6, "Q at the start (x the base gains)"),
}
CHOICES: dict[str, tuple[str, ...]] = {"friction.rate": RATES}
#: the on/off keys
FLAGS = ("drive", "inertia", "static")
#: the keys that take one number for every actuator (task axis) or a list of one each
PER_ACTUATOR = ("friction.coulomb_nominal", "friction.viscous_nominal",
                "friction.inertia_nominal", "friction.static_nominal")


def check_section(sec: dict[str, Any]) -> None:
    """Refuse a flag that is not true/false (the numbers and the rate are checked by the
    scenario's RANGES and CHOICES)."""
    for key in FLAGS:
        if not isinstance(sec.get(key), bool):
            raise ValueError(f"friction.{key}={sec.get(key)!r}: allowed: true or false")


def base_law(controller: str) -> str:
    """The law a ``*_friction`` controller extends (its gain preset's entry), else itself."""
    return FRICTION_LAWS.get(controller, controller)


def terms(sec: dict[str, Any], controller: str, m: int, n: int) -> FrictionTerms | None:
    """The law's :class:`control.friction.FrictionTerms` (None for a law without them).

    Raises:
        ValueError: a ``*_friction`` controller with every term off, or a list of nominal
            values whose length is not the robot's actuator (task-axis) count.
    """
    if controller not in FRICTION_LAWS:
        return None
    if not any(sec[k] for k in FLAGS):
        raise ValueError(f"controller {controller} needs a friction term on: friction.drive, "
                         "friction.inertia or friction.static = true")
    blocks = (("coulomb", m, "actuators"), ("viscous", m, "actuators"),
              ("inertia", m, "actuators"), ("static", n, "task axes"))
    nom: list[float] = []
    lo: list[float] = []
    hi: list[float] = []
    gain: list[float] = []
    for name, size, what in blocks:
        raw, w = sec[f"{name}_nominal"], float(sec[f"{name}_box"])
        if isinstance(raw, list):
            if len(raw) != size:
                raise ValueError(f"friction.{name}_nominal={raw!r} has {len(raw)} values; the "
                                 f"robot has {size} {what} (allowed: one number for all, or "
                                 f"{size} numbers)")
            vals = [float(v) for v in raw]
        else:
            vals = [float(raw)] * size
        nom += vals
        lo += [max(0.0, c - w) for c in vals]
        hi += [c + w for c in vals]
        gain += [float(sec[f"gamma_{name}"])] * size
    return FrictionTerms(m=m, n=n, drive=bool(sec["drive"]), inertia=bool(sec["inertia"]),
                         static=bool(sec["static"]), width=float(sec["width"]),
                         static_width=float(sec["static_width"]), rate=str(sec["rate"]),
                         theta0=tuple(nom), lo=tuple(lo), hi=tuple(hi), gain=tuple(gain),
                         gradient_filter_s=float(sec["gradient_filter_s"]),
                         boost=float(sec["boost"]), boost_level=float(sec["boost_level"]),
                         boost_time_s=float(sec["boost_time_s"]),
                         ls_rate=float(sec["ls_rate"]), ls_norm=float(sec["ls_norm"]),
                         ls_forget_per_s=float(sec["ls_forget_per_s"]),
                         ls_floor=float(sec["ls_floor"]), ls_ceiling=float(sec["ls_ceiling"]),
                         ls_initial=float(sec["ls_initial"]))
