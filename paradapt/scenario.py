"""Scenarios: YAML files shipped in ``paradapt/scenarios/``, validated into typed objects.

A scenario is loaded from ``<robot>.yaml`` (or a file given with ``--scenario``),
then ``--set KEY=VALUE`` overrides are applied (dotted keys reach into sections:
``sensors.camera_noise_m=2e-4``; values are parsed as YAML, so ``[1, 2]`` is a
list), then every field is checked against :data:`RANGES`. Unknown keys and values
outside their range are refused with a :class:`ScenarioError` naming the key and
what is allowed — before anything runs.
"""

from __future__ import annotations

import copy
import math
from dataclasses import MISSING, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from control.composite import KINEMATIC_SOURCES
from control.estimation import MODES as ESTIMATOR_MODES
from control.laws import LAWS, ON_SATURATION
from control.trajectories import KINDS as TRAJECTORY_KINDS
from hal.yamlfile import YamlFileError, load_file
from hal.yamlfile import loads as yaml_loads
from paradapt import asbuilt as _asbuilt
from paradapt import effects as _effects
from paradapt import friction as _friction
from paradapt.errors import ScenarioError
from sim_backend.engines import ENGINES as PLANT_ENGINES

#: ``smooth``: identify θ_k at the homing pose, hold, ramp the reference in; ``paper``:
#: the paper's start (initial estimates, reference released at once)
STARTUP_MODES = ("smooth", "paper")
#: numeric fields: dotted key -> (min, max, unit/meaning)
RANGES: dict[str, tuple[float, float, str]] = {
    "duration_s": (0.01, 86_400.0, "s"),
    "rate_hz": (10.0, 10_000.0, "Hz"),
    "seed": (0, 2**32 - 1, "integer"),
    "projection.kinematic": (0.0, 0.99, "fraction of the nominal value"),
    "projection.dynamic": (0.0, 0.99, "fraction of the nominal value"),
    "projection.zero_halfwidth": (0.0, 1e3, "SI unit of the parameter"),
    "adaptation.leakage_per_s": (0.0, 100.0, "1/s"),
    "adaptation.hold_after_clip_s": (0.0, 60.0, "s"),
    "startup.hold_s": (0.0, 60.0, "s"),
    "startup.ramp_s": (0.0, 60.0, "s"),
    "safety.max_condition": (1.5, 1e12, "condition number"),
    "plant_substep_s": (1e-6, 1e-2, "s"),
    "effort.u_min": (-1e5, 1e5, "N or N·m"),
    "effort.u_max": (-1e5, 1e5, "N or N·m"),
    "effort.mu1": (1e-9, 1e9, "weight > 0"),
    "effort.mu2": (1e-9, 1e9, "weight > 0"),
    "effort.limit_lo": (-1e5, 1e5, "N or N·m"),
    "effort.limit_hi": (-1e5, 1e5, "N or N·m"),
    "sensors.camera_rate_hz": (1.0, 10_000.0, "Hz"),
    "sensors.camera_noise_m": (0.0, 0.1, "m (or rad)"),
    "sensors.camera_latency_s": (0.0, 0.04, "s"),
    "sensors.camera_dropout": (0.0, 0.9, "probability"),
    "sensors.encoder_ppr": (1, 10_000_000, "pulses/rev"),
    "sensors.drum_radius_m": (1e-3, 1.0, "m"),
    "sensors.velocity_noise": (0.0, 10.0, "SI/s"),
    "safety.max_error_m": (1e-4, 10.0, "m (position axes)"),
    "safety.max_error_rad": (1e-4, math.pi, "rad (orientation axes)"),
    "safety.start_tolerance_m": (1e-5, 1.0, "m (position axes)"),
    "safety.start_tolerance_rad": (1e-5, 1.0, "rad (orientation axes)"),
    "safety.camera_stale_s": (1e-3, 1.0, "s"),
    "safety.encoder_stale_cycles": (1, 1000, "cycles"),
    "safety.hold": (0.0, 1e5, "N or N·m"),
    "safety.slack_n": (0.0, 1e5, "N"),
    "safety.brake_engage_s": (0.0, 1.0, "s"),
    "safety.workspace_margin": (0.0, 1.0, "m (or rad)"),
    "composite.gain_n_s_per_m": (0.0, 1e4, "N·s/m; 0: off"),
    "composite.rate_bandwidth_hz": (1.0, 5000.0, "Hz, below rate_hz / 2"),
    **_friction.RANGES,
}
CHOICES: dict[str, tuple[str, ...]] = {
    "robot": ("kamal", "diamond"),
    "controller": LAWS,
    "backend": ("sim", "can", "serial", "cia402", "odrive"),
    "tracker": ("ideal", "vision"),
    "estimator": ESTIMATOR_MODES,
    "trajectory.kind": TRAJECTORY_KINDS,
    "adaptation.on_saturation": ON_SATURATION,
    "startup.mode": STARTUP_MODES,
    "plant.engine": PLANT_ENGINES,
    "composite.kinematic_rate": KINEMATIC_SOURCES,
    **_friction.CHOICES,
}
#: sections added after the first scenario files: filled in when a file lacks them, so an
#: older ``scenario.yaml`` still reruns (a bare number for ``projection`` is both fractions)
SECTION_DEFAULTS: dict[str, dict[str, Any]] = {
    "projection": {"kinematic": 0.15, "dynamic": 0.15, "zero_halfwidth": 0.0},
    "adaptation": {"on_saturation": "freeze", "hold_after_clip_s": 1.0, "leakage_per_s": 0.0},
    "startup": {"mode": "smooth", "identify_kinematics": True, "hold_s": 0.5, "ramp_s": 1.0,
                "polarity_check": "auto"},
    # the simulated drives only (never the hardware file): faults of the wiring and of
    # the drives' own parameters, for the checks that must catch them
    "sim": {"reversed_drives": [], "cia402_drives": {}},
    # the robot as built (paradapt/asbuilt.py); a file without it: truth = description
    "as_built": _asbuilt.DEFAULTS,
    # the simulated plant: its engine, paradapt (its own integrator) | mujoco
    # (sim_backend.engines), and the effects real robots have (paradapt/effects.py; all off)
    "plant": {"engine": "paradapt", **_effects.DEFAULTS},
    # the composite corrective term for elastic cables (control/composite.py): off
    "composite": {"gain_n_s_per_m": 0.0, "rate_bandwidth_hz": 100.0,
                  "kinematic_rate": "reference"},
    # the friction terms of the laws named *_friction (paradapt/friction.py)
    "friction": _friction.DEFAULTS,
}
#: startup.polarity_check: auto = on for real drives, off for simulated ones
#: (paradapt.polarity.enabled)
POLARITY_CHECK = ("auto", True, False)
#: keys of sim.cia402_drives.<drive number> (the simulated CiA 402 drive's own values)
SIM_CIA402_KEYS = {"rated_torque_nm": (1e-4, 1000.0), "gear_ratio": (1e-3, 1e5),
                   "increments_per_rev": (1, 1 << 30), "mode_delay_s": (0.0, 10.0)}
SAFETY_DEFAULTS: dict[str, Any] = {
    "max_condition": 50.0,
    # the stop of a robot that hangs on its cables (paradapt.experiment._stop_settings)
    "brakes": False, "slack_n": 0.0, "brake_engage_s": 0.03,
    # per axis kind: a file written before the split gives one ``max_error`` (see
    # LEGACY_MAX_ERROR); the kind it lacks takes these
    "max_error_m": 0.25, "max_error_rad": 0.5,
    # the first camera frame against the homing pose (hal.supervisor.check_start_pose)
    "start_tolerance_m": 0.01, "start_tolerance_rad": 0.05,
    # the sustained-saturation stop (hal.supervisor.Supervisor.check_feasible): ~1 s of a
    # command clipped in every cycle at 1 kHz; 0 switches it off
    "saturated_cycles": 1000,
}
#: ``safety.hold`` may name this instead of a number: the statics of the last estimated
#: pose (described cable robots; the default of those whose weight hangs on the cables)
HOLD_STATICS = "statics"
#: ``safety.max_error`` of files written before the limits were split by axis kind: it is
#: read as the limit of the axis kind of a robot whose axes are all of one kind, and
#: refused on a robot with both (its meaning there is ambiguous: 0.749 is 0.749 m and 43°)
LEGACY_MAX_ERROR = {"kamal": "max_error_m", "diamond": "max_error_rad"}
#: sensors keys added after the first scenario files (the home-length measurement)
SENSOR_DEFAULTS: dict[str, Any] = {**_asbuilt.SENSOR_DEFAULTS, **_effects.SENSOR_DEFAULTS}
GAIN_KEYS = ("K1", "K2", "delta", "rho", "Gamma", "gamma_k")
#: sections whose keys are free names, checked where they are used: the trajectory's
#: parameters by its kind (control.trajectories), initial_error by the robot's parameters,
#: the presets' names, the disturbance by the runner
FREE_SECTIONS = ("trajectory", "gain_presets", "hardware", "initial_error", "disturbance")
#: keys outside RANGES and CHOICES, checked on their own in validate()
FREE_KEYS = ("safety.infeasible_cycles",)
#: sections whose keys are exactly those of RANGES, CHOICES, FREE_KEYS and the section's
#: newer defaults (SAFETY_DEFAULTS, SENSOR_DEFAULTS)
FIXED_SECTIONS = ("effort", "sensors", "safety")


def section_keys(section: str) -> set[str]:
    """The keys a fixed section (:data:`FIXED_SECTIONS`) allows."""
    dotted = [*RANGES, *CHOICES, *FREE_KEYS]
    keys = {k.split(".", 1)[1] for k in dotted if k.startswith(section + ".")}
    extra = {"safety": SAFETY_DEFAULTS, "sensors": SENSOR_DEFAULTS}.get(section, {})
    return keys | set(extra)


@dataclass
class Scenario:
    """A validated scenario (see ``paradapt/scenarios/kamal.yaml`` for every key)."""

    robot: str
    controller: str
    gains: str
    duration_s: float
    rate_hz: float
    seed: int
    backend: str
    tracker: str
    estimator: str
    trajectory: dict[str, Any]
    initial_error: dict[str, float]
    projection: dict[str, float]
    effort: dict[str, float]
    sensors: dict[str, float]
    safety: dict[str, float]
    plant_substep_s: float
    gain_presets: dict[str, dict[str, dict[str, Any]]]
    hardware: dict[str, Any] | None = None
    adaptation: dict[str, Any] = field(default_factory=lambda: dict(SECTION_DEFAULTS["adaptation"]))
    startup: dict[str, Any] = field(default_factory=lambda: dict(SECTION_DEFAULTS["startup"]))
    #: the simulated drives' faults (``reversed_drives``: drive numbers, 1-based, whose
    #: winch the simulation mounts the other way; ``cia402_drives``: {drive number:
    #: {rated_torque_nm, gear_ratio, increments_per_rev, mode_delay_s}} of the simulated
    #: CiA 402 drives, overriding what the hardware file says); docs/hardware/drive-checks.md
    sim: dict[str, Any] = field(default_factory=lambda: copy.deepcopy(SECTION_DEFAULTS["sim"]))
    #: described robots: an external wrench applied to the simulated plant from t_s on
    #: ({t_s: s, wrench: [n values, N / N·m]}), to test the sustained-infeasibility stop
    disturbance: dict[str, Any] | None = None
    #: the simulated robot's deviation from its description (:mod:`paradapt.asbuilt`)
    as_built: dict[str, Any] = field(default_factory=lambda: copy.deepcopy(_asbuilt.DEFAULTS))
    #: the simulated plant: its engine (``plant.engine``: paradapt | mujoco) and the effects
    #: real robots have (:mod:`paradapt.effects`)
    plant: dict[str, Any] = field(default_factory=lambda: copy.deepcopy(SECTION_DEFAULTS["plant"]))
    #: the composite corrective term for elastic cables added to the law
    #: (:mod:`control.composite`): ``gain_n_s_per_m`` K_f (0: off), ``rate_bandwidth_hz``
    composite: dict[str, Any] = field(
        default_factory=lambda: copy.deepcopy(SECTION_DEFAULTS["composite"]))
    #: the friction terms of the ``*_friction`` laws (:mod:`paradapt.friction`)
    friction: dict[str, Any] = field(default_factory=lambda: dict(_friction.DEFAULTS))

    def law_gains(self) -> dict[str, Any]:
        """The gains of the selected controller from the selected preset (a ``*_friction``
        law without an entry of its own: those of the law it extends)."""
        preset = self.gain_presets[self.gains]
        if self.controller in preset:
            return preset[self.controller]
        return preset[_friction.base_law(self.controller)]

    def to_dict(self) -> dict[str, Any]:
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in fields(self)}


def default_file(robot: str) -> Path:
    """The shipped scenario file of a robot."""
    return Path(str(resources.files("paradapt") / "scenarios" / f"{robot}.yaml"))


def _parse_override(item: str) -> tuple[str, Any]:
    if "=" not in item:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE")
    key, _, raw = item.partition("=")
    try:
        # the files' own reader (hal.yamlfile): "3e-4" and "1e3" are numbers in a --set
        # exactly as in a scenario file (YAML 1.2 floats)
        value = yaml_loads(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ScenarioError(f"--set {key}: value {raw!r} is not valid YAML: "
                            f"{str(exc).splitlines()[0]}") from None
    if not key.strip():
        raise ScenarioError(f"--set {item!r}: the key before '=' is empty")
    return key.strip(), value


def _legacy_max_error(robot: Any, key: str) -> str:
    """The per-kind key a ``safety.max_error`` stands for on ``robot``, or a refusal."""
    new = LEGACY_MAX_ERROR.get(robot) if isinstance(robot, str) else None
    if new is None:
        raise ScenarioError(
            f"{key} is no longer accepted on robot {robot!r}: one value applied to metres and "
            "radians alike; give safety.max_error_m (position axes, m) and "
            "safety.max_error_rad (orientation axes, rad) instead")
    return f"safety.{new}"


def _set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    if key == "safety.max_error":  # the key before the split by axis kind
        key = _legacy_max_error(data.get("robot"), key)
    parts = key.split(".")
    sec = SECTION_DEFAULTS.get(parts[0])
    if sec is not None and isinstance(data.get(parts[0], {}), dict):
        # a section newer than the file: its defaults, so that --set can reach into it
        data[parts[0]] = {**copy.deepcopy(sec), **data.get(parts[0], {})}
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if not isinstance(node, dict) or part not in node:
            raise ScenarioError(f"unknown scenario key {'.'.join(parts[: i + 1])!r} "
                                f"(in --set {key}); known: {sorted(node) if isinstance(node, dict) else []}")
        node = node[part]
    if not isinstance(node, dict):
        raise ScenarioError(f"scenario key {key!r} is not inside a section")
    last = parts[-1]
    in_free_section = parts[0] in FREE_SECTIONS or key in FREE_KEYS or (
        key.startswith(("sim.cia402_drives.", "as_built.deviation."))) or (
        parts[0] == "safety" and last in SAFETY_DEFAULTS)
    if last not in node and not in_free_section:
        raise ScenarioError(f"unknown scenario key {key!r}; known keys here: {sorted(node)}")
    node[last] = value


def load_scenario(robot: str | None = None, path: str | Path | None = None,
                  overrides: list[str] | None = None, **direct: Any) -> Scenario:
    """Load, override and validate a scenario.

    Args:
        robot: robot whose shipped file is the base (default "kamal"), unless ``path``.
        path: a scenario YAML file.
        overrides: ``KEY=VALUE`` strings (``--set``).
        direct: keyword overrides applied first (CLI options such as controller=...).

    Raises:
        ScenarioError: unreadable file, unknown key, or a value out of range.
    """
    from paradapt.robotfile import RobotFileError, default_scenario, is_robot_file

    if path is None and is_robot_file(robot):
        # a described robot without a scenario file: the scenario derived from it
        try:
            base = default_scenario(str(robot))
        except RobotFileError as exc:
            raise ScenarioError(str(exc)) from None
        for key, value in direct.items():
            if value is not None:
                _set_dotted(base, key, value)
        for item in overrides or []:
            _set_dotted(base, *_parse_override(item))
        return validate(base, source=f"default scenario of {robot}")
    if path is not None:
        src = Path(path)
    else:
        rob = robot or "kamal"
        if rob not in CHOICES["robot"]:
            raise ScenarioError(f"robot={rob!r} unknown; allowed: {', '.join(CHOICES['robot'])}")
        src = default_file(rob)
    try:
        data = load_file(src, "scenario file")
    except YamlFileError as exc:
        raise ScenarioError(str(exc)) from None
    if data is None:
        raise ScenarioError(f"scenario file {str(src)!r}: the file is empty; expected a mapping "
                            f"of the scenario keys (see {default_file('kamal')})")
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario file {str(src)!r}: the top level is a "
                            f"{type(data).__name__}; expected a mapping of the scenario keys")
    if path is not None and robot is not None and data.get("robot") != robot:
        raise ScenarioError(f"--robot {robot} with scenario file {str(src)!r}, which is for "
                            f"robot {data.get('robot')!r}: give one or the other, or a "
                            f"{robot} scenario")
    for key, value in direct.items():
        if value is not None:
            _set_dotted(data, key, value)
    for item in overrides or []:
        _set_dotted(data, *_parse_override(item))
    try:
        return validate(data, source=str(src))
    except ScenarioError as exc:
        if str(src) in str(exc):
            raise
        raise ScenarioError(f"{exc} (scenario file {str(src)!r}, after --set and options)") from None


def _check_number(key: str, val: Any, lo: float, hi: float, unit: str) -> None:
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise ScenarioError(f"{key}={val!r} must be a finite number in [{lo:g}, {hi:g}] {unit}")
    if not lo <= val <= hi:
        raise ScenarioError(f"{key}={val!r} out of range: allowed [{lo:g}, {hi:g}] {unit}")


def validate(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Check every field of a scenario mapping and build the :class:`Scenario`."""
    names = {f.name for f in fields(Scenario)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ScenarioError(f"{source}: unknown scenario key(s) {unknown}; known: {sorted(names)}")
    data = _fill_sections(data)
    required = {f.name for f in fields(Scenario)
                if f.default is MISSING and f.default_factory is MISSING}
    missing = sorted(required - set(data))
    if missing:
        raise ScenarioError(f"{source}: missing scenario key(s) {missing}")
    for key in ("trajectory", "initial_error", "effort", "sensors", "safety", "gain_presets"):
        if not isinstance(data[key], dict):
            raise ScenarioError(f"{key}={data[key]!r}: must be a section (a mapping of keys); "
                                f"see {default_file('kamal')}")
    for key in FIXED_SECTIONS:
        extra = sorted(set(data[key]) - section_keys(key), key=str)
        if extra:
            raise ScenarioError(f"{source}: unknown scenario key(s) {[f'{key}.{k}' for k in extra]}; "
                                f"known keys here: {sorted(section_keys(key))}")
    for key in ("robot", "controller", "gains", "backend", "tracker", "estimator"):
        if not isinstance(data[key], str):
            raise ScenarioError(f"{key}={data[key]!r} must be a name (a string)")
    for name, preset in data["gain_presets"].items():
        if not isinstance(preset, dict):
            raise ScenarioError(f"gain_presets.{name}={preset!r}: must be a mapping of "
                                "controller -> gains")
    for key, choices in CHOICES.items():
        val = _get(data, key)
        if key == "robot" and isinstance(val, str) and val.lower().endswith((".yaml", ".yml")):
            continue  # a robot description file (checked when the robot is loaded)
        if val not in choices:
            raise ScenarioError(f"{key}={val!r} not allowed; allowed: {', '.join(choices)}")
    for key, (lo, hi, unit) in RANGES.items():
        val = _get(data, key)
        if key == "safety.hold" and val == HOLD_STATICS:
            continue  # the statics of the last pose (checked against the robot by build)
        if key in _friction.PER_ACTUATOR and isinstance(val, list):
            # one value per actuator (task axis), each in the range; the count is checked
            # against the robot when the law is made
            if not val:
                raise ScenarioError(f"{key}=[]: allowed: a number, or one number per "
                                    "actuator (task axis for static_nominal)")
            for j, v in enumerate(val):
                _check_number(f"{key}[{j}]", v, lo, hi, unit)
            continue
        _check_number(key, val, lo, hi, unit)
    eff = data["effort"]
    if not eff["u_min"] < eff["u_max"]:
        raise ScenarioError(f"effort.u_min={eff['u_min']} must be below effort.u_max={eff['u_max']}")
    if not eff["limit_lo"] <= eff["u_min"] or not eff["u_max"] <= eff["limit_hi"] + 1e-12:
        raise ScenarioError("effort bounds must nest: limit_lo <= u_min < u_max <= limit_hi "
                            f"(got {eff['limit_lo']}, {eff['u_min']}, {eff['u_max']}, "
                            f"{eff['limit_hi']})")
    presets = data["gain_presets"]
    if data["gains"] not in presets:
        raise ScenarioError(f"gains={data['gains']!r} unknown; presets: {', '.join(presets)}")
    gains = presets[data["gains"]].get(data["controller"],
                                      presets[data["gains"]].get(
                                          _friction.base_law(data["controller"])))
    if not isinstance(gains, dict):
        raise ScenarioError(f"gain preset {data['gains']!r} has no entry for controller "
                            f"{data['controller']!r}")
    bad = sorted(set(gains) ^ set(GAIN_KEYS))
    if bad:
        raise ScenarioError(f"gain_presets.{data['gains']}.{data['controller']}: keys must be "
                            f"exactly {list(GAIN_KEYS)} (differs in {bad})")
    for k, v in data["initial_error"].items():
        if not isinstance(v, int | float) or not -0.5 <= v <= 0.5:
            raise ScenarioError(f"initial_error.{k}={v!r} out of range: allowed [-0.5, 0.5] "
                                "(fraction of the nominal value: an extra offset of the "
                                "initial estimate)")
    if abs(data["rate_hz"] / data["sensors"]["camera_rate_hz"] - round(
            data["rate_hz"] / data["sensors"]["camera_rate_hz"])) > 1e-9:
        raise ScenarioError(f"rate_hz={data['rate_hz']} must be a multiple of "
                            f"sensors.camera_rate_hz={data['sensors']['camera_rate_hz']}")
    try:
        _asbuilt.check_section(data["as_built"], data["sensors"])
        data = {**data, "plant": _effects.normalise(data["plant"], data["sensors"])}
        _friction.check_section(data["friction"])
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if not isinstance(data["startup"].get("identify_kinematics"), bool):
        raise ScenarioError(f"startup.identify_kinematics={data['startup'].get('identify_kinematics')!r} "
                            "must be true or false")
    _check_sim(data)
    hw = data.get("hardware")
    if hw is not None and not isinstance(hw, dict):
        raise ScenarioError(f"hardware={hw!r}: must be a mapping of hardware settings, or absent")
    _check_cycles(data)
    bw = float(data["composite"]["rate_bandwidth_hz"])
    if not bw < 0.5 * float(data["rate_hz"]):
        raise ScenarioError(f"composite.rate_bandwidth_hz={bw:g} must be below half the control "
                            f"rate (rate_hz={data['rate_hz']:g}); allowed: < "
                            f"{0.5 * float(data['rate_hz']):g} Hz")
    if not isinstance(data["safety"].get("brakes"), bool):
        raise ScenarioError(f"safety.brakes={data['safety'].get('brakes')!r} must be true or "
                            "false")
    for key in ("infeasible_cycles", "saturated_cycles"):
        ic = data["safety"].get(key, 0)
        if isinstance(ic, bool) or not isinstance(ic, int) or not 0 <= ic <= 1_000_000:
            raise ScenarioError(f"safety.{key}={ic!r} out of range: allowed integer "
                                "[0, 1000000] cycles (0: off)")
    data = dict(data)
    data["seed"] = int(data["seed"])
    return Scenario(**data)


def _check_sim(data: dict[str, Any]) -> None:
    """``startup.polarity_check`` and the ``sim`` section (drive numbers are 1-based)."""
    pc = data["startup"].get("polarity_check")
    if pc not in POLARITY_CHECK or (isinstance(pc, int) and not isinstance(pc, bool)):
        raise ScenarioError(f"startup.polarity_check={pc!r} not allowed; allowed: auto, true, false")
    sim = data["sim"]
    rev = sim["reversed_drives"]
    if not isinstance(rev, list) or any(isinstance(v, bool) or not isinstance(v, int) or not
                                        1 <= v <= 64 for v in rev):
        raise ScenarioError(f"sim.reversed_drives={rev!r}: allowed: a list of drive numbers "
                            "(1 = the first drive), e.g. [2]")
    drv = sim["cia402_drives"]
    if not isinstance(drv, dict):
        raise ScenarioError(f"sim.cia402_drives={drv!r}: allowed: a mapping drive number -> "
                            f"{{{', '.join(sorted(SIM_CIA402_KEYS))}}}")
    for k, spec in drv.items():
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= 64 or not isinstance(
                spec, dict):
            raise ScenarioError(f"sim.cia402_drives.{k}={spec!r}: allowed: a drive number "
                                f"(1 = the first) -> a mapping of {sorted(SIM_CIA402_KEYS)}")
        for key, v in spec.items():
            if key not in SIM_CIA402_KEYS:
                raise ScenarioError(f"unknown scenario key 'sim.cia402_drives.{k}.{key}'; "
                                    f"known keys here: {sorted(SIM_CIA402_KEYS)}")
            lo, hi = SIM_CIA402_KEYS[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi or (
                    key == "increments_per_rev" and not isinstance(v, int)):
                raise ScenarioError(f"sim.cia402_drives.{k}.{key}={v!r} out of range: allowed "
                                    f"[{lo:g}, {hi:g}]")


def _fill_sections(data: dict[str, Any]) -> dict[str, Any]:
    """:data:`SECTION_DEFAULTS` and :data:`SAFETY_DEFAULTS` for what a file leaves out;
    unknown keys inside these sections are refused."""
    data = dict(data)
    proj = data.get("projection")
    if isinstance(proj, int | float) and not isinstance(proj, bool):
        data["projection"] = {"kinematic": proj, "dynamic": proj}
    for sec, defaults in SECTION_DEFAULTS.items():
        given = data.get(sec, {})
        if not isinstance(given, dict):
            raise ScenarioError(f"{sec} must be a section with keys {sorted(defaults)}; "
                                f"got {given!r}")
        extra = sorted(set(given) - set(defaults))
        if extra:
            raise ScenarioError(f"unknown scenario key(s) {[f'{sec}.{k}' for k in extra]}; "
                                f"known keys here: {sorted(defaults)}")
        data[sec] = {**copy.deepcopy(defaults), **given}
    if isinstance(data.get("safety"), dict):
        saf = dict(data["safety"])
        if "max_error" in saf:  # a file written before the split by axis kind
            new = _legacy_max_error(data.get("robot"), "safety.max_error").split(".")[1]
            if new in saf:
                raise ScenarioError(f"safety.max_error and safety.{new} are both given: "
                                    f"give safety.{new} only")
            saf[new] = saf.pop("max_error")
        data["safety"] = {**SAFETY_DEFAULTS, **saf}
    if isinstance(data.get("sensors"), dict):
        data["sensors"] = {**SENSOR_DEFAULTS, **data["sensors"]}
    return data


#: the most control cycles one run may have. The run holds its reference (x, ẋ, ẍ per
#: cycle) in memory, and its summary and plots read the whole log back, so the peak
#: memory grows with the cycle count: 145 MB for 20 s and 1.35 GB for 600 s at 1 kHz
#: (Kamal-ol-molk, plots on; `/usr/bin/time -f %M paradapt run --duration 600`), ~2.1 kB
#: a cycle. 1.8 M cycles (30 min at 1 kHz) stays under ~4 GB; a longer experiment is
#: several runs.
MAX_CYCLES = 1_800_000


def _check_cycles(data: dict[str, Any]) -> None:
    """Refuse runs that cannot run: no control cycle, more cycles than memory allows, a
    camera staleness limit that trips between two healthy frames."""
    dur, rate = float(data["duration_s"]), float(data["rate_hz"])
    n = int(round(dur * rate))
    if n < 1:
        raise ScenarioError(f"duration_s={dur:g} at rate_hz={rate:g} gives {n} control cycles; "
                            f"allowed: duration_s >= {0.5 / rate:g} s (at least one cycle)")
    if n > MAX_CYCLES:
        raise ScenarioError(
            f"duration_s={dur:g} at rate_hz={rate:g} is {n} control cycles; allowed: at most "
            f"{MAX_CYCLES} (duration_s <= {MAX_CYCLES / rate:g} s at this rate): the run keeps "
            "its reference and reads its log back in memory, ~2.1 kB a cycle")
    sen, saf = data["sensors"], data["safety"]
    period = 1.0 / float(sen["camera_rate_hz"])
    age = period + float(sen["camera_latency_s"])
    if float(saf["camera_stale_s"]) <= age:
        raise ScenarioError(
            f"safety.camera_stale_s={saf['camera_stale_s']} s trips between two healthy camera "
            f"frames: a frame comes every {period:g} s (sensors.camera_rate_hz="
            f"{sen['camera_rate_hz']}) and is {float(sen['camera_latency_s']):g} s old on "
            f"arrival; allowed: camera_stale_s > {age:g} s")


def _get(data: dict[str, Any], dotted: str) -> Any:
    node: Any = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ScenarioError(f"missing scenario key {dotted!r}")
        node = node[part]
    return node
