"""The scenario's ``plant`` section: effects real robots have (docs/simulation/plant-effects.md).

Every key is in physical units and off (0, ``none``) by default: the default scenarios
show the law against the robot as built (:mod:`paradapt.asbuilt`) and nothing else; the
lab preset ``paradapt/scenarios/kamal_lab.yaml`` turns them all on at values representative
of the Kamal-ol-molk's hardware. The plant is :class:`sim_backend.effects.EffectsPlant`.
"""

from __future__ import annotations

import copy
import math
from typing import Any

#: the section's keys and defaults (nested: ``wrench`` and ``payload``)
DEFAULTS: dict[str, Any] = {
    "cable_ea_n": 0.0,
    "cable_damping_s": 0.0,
    "cable_extra_length_m": 0.0,
    "drum_inertia_kgm2": 0.0,
    "drive_coulomb": 0.0,
    "drive_viscous": 0.0,
    "torque_bandwidth_hz": 0.0,
    "torque_step": 0.0,
    "static_friction": 0.0,
    "friction_velocity": 1.0e-3,
    # external wrenches on the platform (N, N·m per task axis; [] off), summed, from t_s on
    "wrench": {"t_s": 0.0, "step": [], "sinusoid": [], "frequency_hz": 1.0, "noise": [],
               "bandwidth_hz": 5.0},
    "payload": {"t_s": 10.0, "mass_kg": 0.0},
}
#: sensors keys of these effects (camera latency jitter)
SENSOR_DEFAULTS: dict[str, Any] = {"camera_latency_jitter_s": 0.0}
#: key -> (min, max, unit)
RANGES: dict[str, tuple[float, float, str]] = {
    "cable_ea_n": (0.0, 1e9, "N (EA per cable; 0: rigid)"),
    "cable_damping_s": (0.0, 1.0, "s (Kelvin-Voigt: damping = this x EA/L)"),
    "cable_extra_length_m": (0.0, 100.0, "m (drum to first pulley)"),
    "drum_inertia_kgm2": (0.0, 100.0, "kg·m² at the drum (rotor x gear² + drum)"),
    "drive_coulomb": (0.0, 1e4, "N at the cable (N·m at a joint)"),
    "drive_viscous": (0.0, 1e5, "N·s/m at the cable (N·m·s/rad at a joint)"),
    "torque_bandwidth_hz": (0.0, 1e5, "Hz (0: no lag)"),
    "torque_step": (0.0, 100.0, "N (N·m) effort quantum (0: none)"),
    "static_friction": (0.0, 1e4, "N (N·m) per task axis"),
    "friction_velocity": (1e-6, 1.0, "m/s (rad/s), the sign's smoothing"),
    "wrench.t_s": (0.0, 86_400.0, "s"),
    "wrench.frequency_hz": (0.0, 1e3, "Hz"),
    "wrench.bandwidth_hz": (1e-3, 1e3, "Hz"),
    "payload.t_s": (0.0, 86_400.0, "s"),
    "payload.mass_kg": (-1e3, 1e4, "kg added to the platform"),
}
#: the wrench's amplitude keys: a step, a sinusoid's amplitude, band-limited noise's std
WRENCH_KINDS = ("step", "sinusoid", "noise")


def normalise(sec: Any, sensors: dict[str, Any], n: int | None = None) -> dict[str, Any]:
    """The section with its nested defaults filled in, checked (ValueError naming the key
    and the allowed range). ``n``: the robot's task dimension (the wrench's length)."""
    if not isinstance(sec, dict):
        raise ValueError(f"plant={sec!r} must be a section with keys {sorted(DEFAULTS)}")
    out = {**copy.deepcopy(DEFAULTS), **sec}
    for sub in ("wrench", "payload"):
        given = out[sub]
        if not isinstance(given, dict):
            raise ValueError(f"plant.{sub}={given!r} must be a section with keys "
                             f"{sorted(DEFAULTS[sub])}")
        extra = sorted(set(given) - set(DEFAULTS[sub]))
        if extra:
            raise ValueError(f"unknown scenario key(s) {[f'plant.{sub}.{k}' for k in extra]}; "
                             f"known keys here: {sorted(DEFAULTS[sub])}")
        out[sub] = {**DEFAULTS[sub], **given}
    # (unknown top-level keys of the section are refused by the scenario's section fill,
    # which knows every key of it, this module's and the plant engine's)
    for key, (lo, hi, unit) in RANGES.items():
        node: Any = out
        for part in key.split("."):
            node = node[part]
        if isinstance(node, bool) or not isinstance(node, int | float) or not (
                math.isfinite(node) and lo <= node <= hi):
            raise ValueError(f"plant.{key}={node!r} out of range: allowed [{lo:g}, {hi:g}] {unit}")
    w = out["wrench"]
    for kind in WRENCH_KINDS:
        val = w[kind]
        if not isinstance(val, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in val):
            raise ValueError(f"plant.wrench.{kind}={val!r} must be a list of finite numbers "
                             "(N, N·m per task axis), or [] (off)")
        if val and n is not None and len(val) != n:
            raise ValueError(f"plant.wrench.{kind} has {len(val)} entries; the robot has {n} "
                             "task axes (N, N·m on each), or [] (off)")
    if out["drum_inertia_kgm2"] > 0 and out["cable_ea_n"] <= 0:
        raise ValueError("plant.drum_inertia_kgm2 > 0 needs elastic cables: set plant.cable_ea_n "
                         "> 0 (with rigid cables the drum's inertia would be the platform's)")
    jit = sensors.get("camera_latency_jitter_s", 0.0)
    if isinstance(jit, bool) or not isinstance(jit, int | float) or not 0 <= jit <= 0.04:
        raise ValueError(f"sensors.camera_latency_jitter_s={jit!r} out of range: allowed "
                         "[0, 0.04] s")
    return out


def to_effects(sec: dict[str, Any], drum_radius_m: float, seed: int) -> Any:
    """The :class:`sim_backend.effects.PlantEffects` of a normalised section."""
    from sim_backend.effects import PlantEffects

    w, p = sec["wrench"], sec["payload"]
    return PlantEffects(
        cable_ea_n=float(sec["cable_ea_n"]), cable_damping_s=float(sec["cable_damping_s"]),
        cable_extra_length_m=float(sec["cable_extra_length_m"]),
        drum_inertia_kgm2=float(sec["drum_inertia_kgm2"]), drum_radius_m=float(drum_radius_m),
        drive_coulomb=float(sec["drive_coulomb"]), drive_viscous=float(sec["drive_viscous"]),
        torque_bandwidth_hz=float(sec["torque_bandwidth_hz"]),
        torque_step=float(sec["torque_step"]), static_friction=float(sec["static_friction"]),
        friction_velocity=float(sec["friction_velocity"]),
        wrench_t_s=float(w["t_s"]), wrench_step=tuple(float(v) for v in w["step"]),
        wrench_sinusoid=tuple(float(v) for v in w["sinusoid"]),
        wrench_noise=tuple(float(v) for v in w["noise"]),
        wrench_frequency_hz=float(w["frequency_hz"]),
        wrench_bandwidth_hz=float(w["bandwidth_hz"]), payload_t_s=float(p["t_s"]),
        payload_kg=float(p["mass_kg"]), seed=int(seed))
