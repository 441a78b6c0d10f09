"""Cable-robot description files (YAML): loading, validation, default scenario.

A description (every unit SI; examples in ``paradapt/robots/``)::

    name: planar4                 # text
    kind: xyth                    # xy (planar point mass) | xyth (planar, rotation) | xyz (spatial)
    gravity_m_s2: [0.0, -9.81]    # world frame: 2 entries planar, 3 spatial
    platform:
      mass_kg: 2.0                # (0, 1e4]
      com_m: [0.0, 0.0]           # centre of mass in the platform frame, relative to p
      inertia_kgm2: [0.02]        # about the com: [Izz] planar (xyth), [Ixx, Iyy, Izz, Ixy,
                                  # Ixz, Iyz] spatial; omitted for xy
    cables:                       # m >= n + 1 actuators
      - name: c1
        anchor: [ax1, 0.0]        # base anchor, world frame, m: a number, or the name of an
                                  # uncertain parameter (declared under parameters)
        attachment: [-0.1, -0.05] # platform frame, m (xy: usually zeros)
        tension_min_n: 5.0        # [0, tension_max_n)
        tension_max_n: 200.0      # (0, 1e5]
        drum_radius_m: 0.03       # (0, 1]
        actuator: m1              # optional: cables naming the same actuator are wound by
                                  # it in series and carry its tension (same limits required)
    parameters:                   # uncertain geometry, adapted: name -> nominal (and true)
      ax1: {nominal: 0.0, true: 0.0}
    uncertain_anchors: none       # optional: all | none — "all" turns every numeric anchor
                                  # coordinate into a parameter a<k><axis> (k = cable number)
    home: [0.0, 0.0, 0.0]         # task coordinates at home (xyz: the position only)
    home_orientation_rad: [0, 0, 0]  # xyz only: R0 as a rotation vector
    workspace:                    # task-space box (orientation axes in rad, |.| <= pi/2)
      lo: [-0.5, -0.5, -0.3]
      hi: [0.5, 0.5, 0.3]
    true_mass_kg: 1.1             # optional: the simulated plant's mass (default mass_kg)
    notes: free text              # optional, ignored

The platform frame's origin is the reference point p whose coordinates are the task
position; attachments, centre of mass and inertia are given in that frame. The parameter
``true`` values (default: nominal) are the simulated plant's. The workspace box is what
the trajectory must stay inside (checked before a run) and, widened by the scenario's
``safety.workspace_margin``, the supervisor's box.

Errors (:class:`RobotFileError`) name the file, the key, its line and the allowed range.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from control.robots.described import (
    KINDS,
    ActuatorDesc,
    CableDesc,
    DescribedCableRobot,
    KinParam,
    RobotDescription,
)
from hal.yamlfile import YamlFileError, clip, compose, construct_scalar, decode_text, read_bytes


class RobotFileError(ValueError):
    """A description is unreadable or out of range; the message names key and line."""


def is_robot_file(name: str | None) -> bool:
    """True when ``name`` looks like a description file (``*.yaml`` / ``*.yml``)."""
    return bool(name) and str(name).lower().endswith((".yaml", ".yml"))


#: size cap of a description file, bytes (the largest shipped one is under 4 KiB)
MAX_FILE_BYTES = 1 << 20
#: most cables a description may have: every per-cycle array is O(cables); the tension
#: distribution's memory is O(cables x n) at any redundancy (:mod:`control.distribution`)
MAX_CABLES = 100
#: lightest platform, kg: below it the dynamics are numerically meaningless
MIN_MASS_KG = 1e-3


def _to_py(node: yaml.Node, path: str, lines: dict[str, int], src: str) -> Any:
    """The node's value (as :mod:`hal.yamlfile` reads it), recording each key's line and
    refusing a key given twice."""
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for k, v in node.value:
            if not isinstance(k, yaml.ScalarNode):
                raise RobotFileError(f"{src}, line {k.start_mark.line + 1}: a key must be a "
                                     "plain scalar")
            key = str(construct_scalar(k))
            where = f"{path}.{key}" if path else key
            if key in out:
                raise RobotFileError(f"{src}, line {k.start_mark.line + 1}: duplicate key "
                                     f"{clip(where)!r} (first given on line {lines[where]}); "
                                     "each key may be given once")
            out[key] = _to_py(v, where, lines, src)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_py(v, f"{path}[{i}]", lines, src) for i, v in enumerate(node.value)]
    return construct_scalar(node)


class _Ctx:
    def __init__(self, src: str, lines: dict[str, int]) -> None:
        self.src = src
        self.lines = lines

    def err(self, key: str, msg: str) -> RobotFileError:
        line = self.lines.get(key)
        while line is None and ("." in key or "[" in key):
            key = key.rsplit(".", 1)[0] if key.rfind(".") > key.rfind("[") else key.rsplit("[", 1)[0]
            line = self.lines.get(key)
        where = f"{self.src}, line {line}" if line else self.src
        return RobotFileError(f"{where}: {msg}")

    def num(self, data: dict, key: str, path: str, lo: float, hi: float, unit: str,
            default: float | None = None, lo_open: bool = False) -> float:
        if key not in data:
            if default is not None:
                return default
            raise self.err(path, f"missing key {path!r} ({unit}, allowed "
                           f"{'(' if lo_open else '['}{lo:g}, {hi:g}])")
        v = data[key]
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or not (lo < v <= hi if lo_open else lo <= v <= hi):
            raise self.err(f"{path}", f"{path}={v!r} out of range: allowed "
                           f"{'(' if lo_open else '['}{lo:g}, {hi:g}] {unit}")
        return float(v)

    def vec(self, data: dict, key: str, path: str, size: int, unit: str,
            lim: float = 1e4, allow_names: bool = False) -> tuple:
        if key not in data:
            raise self.err(path, f"missing key {path!r}: a list of {size} numbers ({unit})")
        v = data[key]
        if not isinstance(v, list) or len(v) != size:
            raise self.err(path, f"{path}={v!r} must be a list of {size} entries ({unit})")
        out: list[Any] = []
        for i, e in enumerate(v):
            if allow_names and isinstance(e, str):
                out.append(e)
                continue
            if isinstance(e, bool) or not isinstance(e, int | float) or not math.isfinite(e) \
                    or abs(e) > lim:
                what = "a number or a parameter name" if allow_names else "a finite number"
                raise self.err(f"{path}[{i}]", f"{path}[{i}]={e!r} must be {what} in "
                               f"[-{lim:g}, {lim:g}] {unit}")
            out.append(float(e))
        return tuple(out)


TOP_KEYS = ("name", "kind", "gravity_m_s2", "platform", "cables", "parameters",
            "uncertain_anchors", "home", "home_orientation_rad", "workspace", "true_mass_kg",
            "notes")
PLATFORM_KEYS = ("mass_kg", "com_m", "inertia_kgm2")
CABLE_KEYS = ("name", "anchor", "attachment", "tension_min_n", "tension_max_n", "drum_radius_m",
              "actuator")
PARAMETER_KEYS = ("nominal", "true")
WORKSPACE_KEYS = ("lo", "hi")
#: every section of a description and the keys it allows, as parse_description uses them
#: (the documentation's key reference is generated from this)
SECTIONS: dict[str, tuple[str, ...]] = {
    "": TOP_KEYS, "platform": PLATFORM_KEYS, "cables[]": CABLE_KEYS,
    "parameters.<name>": PARAMETER_KEYS, "workspace": WORKSPACE_KEYS}


def parse_description(text: str, source: str = "<description>") -> RobotDescription:
    """Validate a description's YAML text into a :class:`RobotDescription`."""
    from hal.yamlfile import _one_line

    try:
        root = compose(text)
    except yaml.YAMLError as exc:
        raise RobotFileError(f"{source}: not valid YAML ({_one_line(exc)})") from None
    lines: dict[str, int] = {}
    data = _to_py(root, "", lines, source) if root is not None else None
    cx = _Ctx(source, lines)
    if not isinstance(data, dict):
        raise RobotFileError(f"{source}: a description must be a mapping at top level")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise cx.err(unknown[0], f"unknown key(s) {unknown}; allowed: {list(TOP_KEYS)}")
    name = str(data.get("name", Path(source).stem))
    kind = data.get("kind")
    if kind not in KINDS:
        raise cx.err("kind", f"kind={kind!r} not allowed; allowed: {', '.join(KINDS)}")
    d = 3 if kind == "xyz" else 2
    n = {"xy": 2, "xyth": 3, "xyz": 6}[kind]
    grav = cx.vec(data, "gravity_m_s2", "gravity_m_s2", d, "m/s²", lim=100.0)
    plat = data.get("platform")
    if not isinstance(plat, dict):
        raise cx.err("platform", "missing section 'platform' (mass_kg, com_m, inertia_kgm2)")
    bad = sorted(set(plat) - set(PLATFORM_KEYS))
    if bad:
        raise cx.err(f"platform.{bad[0]}", f"unknown key(s) platform.{bad}; allowed: mass_kg, "
                     "com_m, inertia_kgm2")
    mass = cx.num(plat, "mass_kg", "platform.mass_kg", MIN_MASS_KG, 1e4, "kg")
    com = cx.vec(plat, "com_m", "platform.com_m", d, "m", lim=10.0) if "com_m" in plat else (
        (0.0,) * d)
    if kind == "xy":
        inertia: tuple = ()
    else:
        size = 1 if kind == "xyth" else 6
        inertia = cx.vec(plat, "inertia_kgm2", "platform.inertia_kgm2", size, "kg·m²", lim=1e4)
        if kind == "xyth" and not inertia[0] > 0:
            raise cx.err("platform.inertia_kgm2", f"platform.inertia_kgm2[0]={inertia[0]} must "
                         "be > 0 kg·m² (Izz about the centre of mass)")
        if kind == "xyz":
            ixx, iyy, izz, ixy, ixz, iyz = inertia
            mat = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            if np.min(np.linalg.eigvalsh(mat)) <= 0:
                raise cx.err("platform.inertia_kgm2", "platform.inertia_kgm2 must be positive "
                             "definite (Ixx, Iyy, Izz, Ixy, Ixz, Iyz about the centre of mass)")
    true_mass = cx.num(data, "true_mass_kg", "true_mass_kg", MIN_MASS_KG, 1e4, "kg",
                       default=mass)
    # parameters
    params_raw = data.get("parameters") or {}
    if not isinstance(params_raw, dict):
        raise cx.err("parameters", "parameters must map names to {nominal: m, true: m}")
    params: list[KinParam] = []
    for pname, spec in params_raw.items():
        path = f"parameters.{pname}"
        if isinstance(spec, int | float) and not isinstance(spec, bool):
            spec = {"nominal": spec}
        if not isinstance(spec, dict) or set(spec) - set(PARAMETER_KEYS):
            raise cx.err(path, f"{path} must be a number or {{nominal: m, true: m}}")
        nom = cx.num(spec, "nominal", f"{path}.nominal", -1e4, 1e4, "m")
        tru = cx.num(spec, "true", f"{path}.true", -1e4, 1e4, "m", default=nom)
        params.append(KinParam(str(pname), nom, tru))
    pnames = {p.name for p in params}
    # cables
    cab_raw = data.get("cables")
    if not isinstance(cab_raw, list) or not cab_raw:
        raise cx.err("cables", "missing or empty 'cables' list")
    if len(cab_raw) > MAX_CABLES:
        raise cx.err("cables", f"{len(cab_raw)} cables; allowed at most {MAX_CABLES}")
    ua = data.get("uncertain_anchors", "none")
    if ua not in ("all", "none"):
        raise cx.err("uncertain_anchors", f"uncertain_anchors={ua!r} not allowed; allowed: all, none")
    cables: list[CableDesc] = []
    acts: dict[str, ActuatorDesc] = {}
    act_order: list[str] = []
    used: set[str] = set()
    ckeys = set(CABLE_KEYS)
    for i, c in enumerate(cab_raw):
        path = f"cables[{i}]"
        if not isinstance(c, dict):
            raise cx.err(path, f"{path} must be a mapping with keys {sorted(ckeys)}")
        bad = sorted(set(c) - ckeys)
        if bad:
            raise cx.err(f"{path}.{bad[0]}", f"unknown key(s) {bad} in {path}; allowed: "
                         f"{sorted(ckeys)}")
        cname = str(c.get("name", f"c{i + 1}"))
        anchor = list(cx.vec(c, "anchor", f"{path}.anchor", d, "m", allow_names=True))
        seen: set[str] = set()
        for j, v in enumerate(anchor):
            if isinstance(v, str):
                if v not in pnames:
                    raise cx.err(f"{path}.anchor[{j}]", f"{path}.anchor[{j}] names {v!r}, which "
                                 f"is not under 'parameters' (declared: {sorted(pnames)})")
                if v in seen:
                    raise cx.err(f"{path}.anchor[{j}]", f"{path}.anchor uses parameter {v!r} "
                                 "twice; one parameter per coordinate of an anchor")
                seen.add(v)
                used.add(v)
            elif ua == "all":
                pn = f"a{i + 1}{'xyz'[j]}"
                if pn in pnames:
                    raise cx.err(f"{path}.anchor", f"parameter name {pn!r} (made by "
                                 "uncertain_anchors: all) is already declared")
                params.append(KinParam(pn, float(v), float(v)))
                pnames.add(pn)
                used.add(pn)
                anchor[j] = pn
        att = cx.vec(c, "attachment", f"{path}.attachment", d, "m", lim=100.0) if (
            "attachment" in c) else (0.0,) * d
        tmax = cx.num(c, "tension_max_n", f"{path}.tension_max_n", 0.0, 1e5, "N", lo_open=True)
        tmin = cx.num(c, "tension_min_n", f"{path}.tension_min_n", 0.0, tmax, "N", default=0.0)
        if tmin >= tmax:
            raise cx.err(f"{path}.tension_min_n", f"{path}.tension_min_n={tmin} must be below "
                         f"tension_max_n={tmax} N")
        drum = cx.num(c, "drum_radius_m", f"{path}.drum_radius_m", 0.0, 1.0, "m", lo_open=True,
                      default=0.03)
        aname = str(c.get("actuator", f"act{i + 1}:{cname}"))
        spec = ActuatorDesc(str(c.get("actuator", cname)), tmin, tmax, drum)
        if aname in acts:
            prev = acts[aname]
            if (prev.tension_min_n, prev.tension_max_n, prev.drum_radius_m) != (tmin, tmax, drum):
                raise cx.err(path, f"{path} shares actuator {aname!r} with an earlier cable but "
                             "its tension limits or drum radius differ; a group has one of each")
        else:
            acts[aname] = spec
            act_order.append(aname)
        cables.append(CableDesc(cname, tuple(anchor), att, act_order.index(aname)))
    unused = sorted(pnames - used)
    if unused:
        raise cx.err(f"parameters.{unused[0]}", f"parameter(s) {unused} appear in no anchor")
    m = len(act_order)
    if m < n + 1:
        raise cx.err("cables", f"{m} actuators for a {kind} platform (n = {n}); a cable robot "
                     f"needs m >= n + 1 = {n + 1}")
    home = cx.vec(data, "home", "home", d if kind == "xyz" else n, "m (rad for th)", lim=1e4)
    rot0 = (0.0, 0.0, 0.0)
    if kind == "xyz":
        rot0 = cx.vec(data, "home_orientation_rad", "home_orientation_rad", 3, "rad",
                      lim=math.pi) if "home_orientation_rad" in data else rot0
        home = (*home, 0.0, 0.0, 0.0)
    elif "home_orientation_rad" in data:
        raise cx.err("home_orientation_rad", "home_orientation_rad is for kind xyz only")
    ws = data.get("workspace")
    if not isinstance(ws, dict) or set(ws) != set(WORKSPACE_KEYS):
        raise cx.err("workspace", "missing or malformed 'workspace': {lo: [...], hi: [...]} with "
                     f"{n} entries each (task coordinates)")
    lo = cx.vec(ws, "lo", "workspace.lo", n, "m / rad", lim=1e4)
    hi = cx.vec(ws, "hi", "workspace.hi", n, "m / rad", lim=1e4)
    for i in range(n):
        if not lo[i] < hi[i]:
            raise cx.err("workspace.lo", f"workspace.lo[{i}]={lo[i]} must be below "
                         f"workspace.hi[{i}]={hi[i]}")
        if i >= d and (abs(lo[i]) > math.pi / 2 or abs(hi[i]) > math.pi / 2):
            raise cx.err("workspace.lo", f"workspace orientation axis {i}: [{lo[i]}, {hi[i]}] rad "
                         "outside the allowed [-pi/2, pi/2] (the rotation vector about home is "
                         "singularity-free well inside |phi| < pi)")
        if not lo[i] <= home[i] <= hi[i]:
            raise cx.err("home", f"home[{i}]={home[i]} is outside workspace [{lo[i]}, {hi[i]}]")
    desc = RobotDescription(name=name, kind=kind, mass_kg=mass, com_m=com, inertia_kgm2=inertia,
                            gravity_m_s2=grav, cables=tuple(cables),
                            actuators=tuple(acts[a] for a in act_order), params=tuple(params),
                            home=tuple(home), workspace_lo=lo, workspace_hi=hi,
                            home_rotation=rot0, source=source,
                            extra={"true_mass_kg": true_mass})
    try:
        robot = DescribedCableRobot(desc)
        x0 = np.asarray(desc.home)
        lengths = robot.cable_lengths(x0, robot.true_parameters())
        if np.min(lengths) <= 1e-6:
            raise ValueError(f"a cable has zero length at home ({lengths.round(6).tolist()} m)")
        rank = np.linalg.matrix_rank(robot.wrench_matrix(x0, robot.true_parameters()))
        if rank < n:
            raise ValueError(f"Jᵀ at home has rank {rank} < n = {n}: the cables cannot hold "
                             "every direction (check the anchors and attachments)")
    except ValueError as exc:
        raise RobotFileError(f"{source}: {exc}") from None
    return desc


def load_description(path: str | Path) -> RobotDescription:
    """Read a description file through the project's reader (a regular UTF-8 file of at
    most :data:`MAX_FILE_BYTES`) and validate it (:func:`parse_description`)."""
    p = Path(path)
    try:
        text = decode_text(read_bytes(p, "robot description", MAX_FILE_BYTES), p,
                           "robot description")
    except YamlFileError as exc:
        raise RobotFileError(str(exc)) from None
    return parse_description(text, str(p))


def load_robot(path: str | Path) -> DescribedCableRobot:
    """The :class:`DescribedCableRobot` of a description file."""
    return DescribedCableRobot(load_description(path))


def dump_description(desc: RobotDescription) -> str:
    """A description as YAML text in the format above (used by ``import-caspr``)."""
    d = 3 if desc.kind == "xyz" else 2
    out: dict[str, Any] = {"name": desc.name, "kind": desc.kind,
                           "gravity_m_s2": list(desc.gravity_m_s2),
                           "platform": {"mass_kg": desc.mass_kg, "com_m": list(desc.com_m)}}
    if desc.inertia_kgm2:
        out["platform"]["inertia_kgm2"] = list(desc.inertia_kgm2)
    cables = []
    grouped = len(desc.actuators) != len(desc.cables)
    for c in desc.cables:
        a = desc.actuators[c.actuator]
        entry = {"name": c.name, "anchor": list(c.anchor), "attachment": list(c.attachment),
                 "tension_min_n": a.tension_min_n, "tension_max_n": a.tension_max_n,
                 "drum_radius_m": a.drum_radius_m}
        if grouped:
            entry["actuator"] = a.name
        cables.append(entry)
    out["cables"] = cables
    out["parameters"] = {p.name: {"nominal": p.nominal, "true": p.true} for p in desc.params}
    out["home"] = list(desc.home[:d]) if desc.kind == "xyz" else list(desc.home)
    if desc.kind == "xyz":
        out["home_orientation_rad"] = list(desc.home_rotation)
    out["workspace"] = {"lo": list(desc.workspace_lo), "hi": list(desc.workspace_hi)}
    return yaml.safe_dump(_plain(out), sort_keys=False, default_flow_style=None)


def _plain(v: Any) -> Any:
    """numpy scalars to Python floats, recursively (for safe_dump)."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


# --- the default scenario of a described robot ------------------------------------------
#: default feedback gains per unit of the axis's inertia M_ii at home: K2/M_ii = 800 s⁻²,
#: K1/M_ii = 80 s⁻¹ — four (two) times the Kamal-ol-molk's 200 and 40: with many anchor
#: parameters the estimates settle more slowly and the stiffer loop keeps the error
#: below 1 mm meanwhile (the 200/40 pair gave 1–3 mm steady RMS on the spatial example)
K2_PER_INERTIA = 800.0
K1_PER_INERTIA = 80.0
#: adaptation gains scaled as the Kamal-ol-molk's defaults (Γ = 1 at m = 0.25 kg,
#: γ_k = 0.2 at ~1 m cables and ~10 N tensions): see :func:`default_scenario`
GAMMA_M_COEF = 4.0
#: the default lower tension bound u_min of a described robot, as a fraction of its
#: weakest cable's rating, when the description's own tension_min_n is lower: a cable
#: commanded at 0 N goes slack (the straight-cable model and the encoders' lengths then
#: no longer hold). 2 % of the rating is twice the slack threshold below, and well above
#: a drive's torque resolution and drum friction (~0.1-1 % of the rating)
TAUT_FRACTION = 0.02
#: the default slack threshold (``safety.slack_n``) as a fraction of the weakest rating:
#: a measured tension below it is a slack cable and a fault
SLACK_FRACTION = 0.01
GAMMA_K_COEF = 80.0
#: trajectory: period of the figure-eight, s, and its first amplitude as a fraction of
#: the workspace half-range (shrunk by 0.7 until the check passes with margin)
PERIOD_S = 5.0
#: amplitude reductions (×0.7 each) tried before the default trajectory is given up on
TRAJECTORY_TRIES = 8
#: the conditioning guard (``safety.max_condition``): at least 50 (the hand-written robots'
#: value), and above what the robot's own geometry needs along its default motion — this
#: factor times the largest cond(Ĵᵀ) there under the nominal model, the initial estimates
#: and the uncertainty box's corners. cond(Ĵᵀ) mixes metres and radians, so a small
#: platform in a large frame (CASPR's Cubic_Spatial: 12 × 6 × 3 cm in a 1 m cube, 65 at
#: home) is well-posed above 50; the guard is for estimates that drift towards a
#: singularity, not for the robot's design.
CONDITION_MARGIN = 1.5
MIN_CONDITION_LIMIT = 50.0
AMPLITUDE_FRACTION = 0.25


def _trajectory(robot: DescribedCableRobot, scale: float) -> dict[str, Any]:
    """A figure-eight about home (spatial: its analogue on every axis), starting at home."""
    lo = np.asarray(robot.desc.workspace_lo)
    hi = np.asarray(robot.desc.workspace_hi)
    home = robot.home
    half = np.minimum(hi - home, home - lo)
    w = 2 * math.pi / PERIOD_S
    if robot.kind == "xy":
        mult = [1.0, 2.0]
        frac = [1.0, 0.5]
    elif robot.kind == "xyth":
        mult = [1.0, 2.0, 1.0]
        frac = [1.0, 0.5, 0.5]
    else:
        mult = [1.0, 2.0, 1.0, 1.0, 2.0, 1.0]
        frac = [1.0, 0.5, 0.3, 0.3, 0.3, 0.3]
    amp = [float(AMPLITUDE_FRACTION * scale * f * h) for f, h in zip(frac, half, strict=True)]
    return {"kind": "sinusoids", "offset": [float(v) for v in home], "amplitude": amp,
            "omega": [w * k for k in mult], "phase": [0.0] * robot.n}


def _uncertain_sets(robot: DescribedCableRobot, init: dict[str, float],
                    projection: dict[str, float]) -> dict[str, Any]:
    """The parameter sets the run's pre-start check uses besides the nominal model: the
    initial estimates and the corners of the projection boxes (as
    :func:`paradapt.experiment.build` forms them, seed 0)."""
    from control.robots.base import ParameterSet
    from control.workspace import box_corners
    from paradapt.estimates import initial_estimates, projection_boxes

    k0, m0 = initial_estimates(robot, robot.nominal_parameters(), init)
    box_k, box_m = projection_boxes(robot, robot.nominal_parameters(), projection, k0, m0)
    sets: dict[str, Any] = {"initial estimates": ParameterSet(k0, m0)}
    nk = len(k0)
    for i, c in enumerate(box_corners(np.concatenate([box_k[0], box_m[0]]),
                                      np.concatenate([box_k[1], box_m[1]]), 32, seed=0)):
        sets[f"corner {i + 1}"] = ParameterSet(c[:nk], c[nk:])
    return sets


def _condition_limit(robot: DescribedCableRobot, traj: dict[str, Any],
                     sets: dict[str, Any]) -> float:
    """``safety.max_condition`` for the derived scenario: ``CONDITION_MARGIN`` × the largest
    cond(Ĵᵀ) along one period of ``traj`` (every 0.1 s) under each parameter set, at least
    ``MIN_CONDITION_LIMIT``."""
    from control.trajectories import make_trajectory

    x, _, _ = make_trajectory(**traj).sample_many(np.arange(0.0, PERIOD_S, 0.1))
    worst = max(float(np.linalg.cond(robot.wrench_matrix(v, ps)))
                for ps in sets.values() for v in x)
    return float(max(MIN_CONDITION_LIMIT, round(CONDITION_MARGIN * worst, 1)))


#: the derived scenario's robot as built (paradapt/asbuilt.py): each anchor coordinate within
#: ±5 mm of the description (a frame surveyed with a tape or a laser meter), each platform
#: attachment within ±1 mm (machined), the mass and inertia within ±10 %
AS_BUILT: dict[str, Any] = {"mode": "drawn", "kinematic": 0.0, "dynamic": 0.10,
                            "anchors_mm": 5.0, "attachments_mm": 1.0}
#: standard deviation of each cable's measured home length, m
HOME_ERROR_M = 1.0e-3


def default_scenario(path: str | Path) -> dict[str, Any]:
    """The scenario ``paradapt run --robot FILE`` uses when no scenario file is given.

    * trajectory: :func:`_trajectory`, its amplitude shrunk by 0.7 (up to 8 times) until
      the desired motion is wrench-feasible with tensions in [u_min, 0.8 × each cable's u_max] under the
      nominal model (margin for the uncertainty and the feedback) and in [u_min, u_max]
      under the initial estimates and the uncertainty box's corners (what ``paradapt run``
      checks before it starts: so the derived scenario is not refused by its own run);
    * gains scaled to the platform: K2 = 800 M_ii, K1 = 80 M_ii (M at home), δ = 100,
      ρ = 1; Γ_j = 4 s_j²/m and γ_k = 80 m l²/u² with s_j the parameter's scale (its
      value, m·r or m·r²), l the mean cable length and u the mean tension at home —
      the Kamal-ol-molk defaults' values carried over by dimensional scaling;
    * the robot as built (:data:`AS_BUILT`, drawn per seed) and home lengths measured to
      :data:`HOME_ERROR_M`; the initial estimates are the nominal values; projection boxes
      centred on the nominal values, ±8 % of the scale for the anchors and ±12 % for the dynamic
      parameters (they hold the initial estimates; a wider box lets the adaptation wander
      where the box corners are no longer wrench-feasible);
    * sustained infeasibility (50 cycles) is a safe stop; the conditioning guard
      ``safety.max_condition`` is :func:`_condition_limit` (50 unless the robot's own
      geometry needs more);
    * cables kept taut: ``u_min`` is the largest of the cables' ``tension_min_n`` and
      :data:`TAUT_FRACTION` of the weakest rating, and a measured tension below
      :data:`SLACK_FRACTION` of it (``safety.slack_n``) is a fault;
    * the safe stop of a robot whose weight hangs on its cables (gravity in the task
      space): it holds the statics of the last estimated pose (``safety.hold: statics``)
      and closes the drives' holding brakes before it disables (``safety.brakes``).
    """
    from control.distribution import distribute_wrench
    from control.trajectories import make_trajectory
    from control.workspace import first_infeasible

    p = Path(path).resolve()
    robot = load_robot(p)
    nom = robot.nominal_parameters()
    u_min = max(float(np.max(robot.effort_min)),
                TAUT_FRACTION * float(np.min(robot.effort_max)))
    slack_n = min(SLACK_FRACTION * float(np.min(robot.effort_max)), u_min)
    suspended = robot.hangs_on_cables
    # the scenario's u_max is the largest rating; each cable keeps its own (the law and the
    # distribution take min(rating_i, u_max)), so one weaker cable limits only itself
    u_max = float(np.max(robot.effort_max))
    level = 0.1
    home = robot.home
    mm = robot.mass_matrix(home, nom.dyn)
    diag = np.diag(mm)
    zero = np.zeros(robot.n)
    w_home = robot.dyn_regressor(home, zero, zero, zero) @ nom.dyn
    lo = np.full(robot.m, u_min)
    hi = np.minimum(robot.effort_max, u_max)
    u_home, _ = distribute_wrench(robot.wrench_matrix(home, nom), w_home, lo, hi, level)
    l_mean = float(np.mean(robot.cable_lengths(home, nom)))
    u_mean = float(np.mean(u_home))
    mass = float(nom.dyn[0])
    scales = robot.error_scale
    nk = len(robot.kin_names)
    gamma_m = [GAMMA_M_COEF * float(s) ** 2 / mass for s in scales[nk:]]
    gamma_k = GAMMA_K_COEF * mass * l_mean ** 2 / u_mean ** 2
    # the estimates start at the nominal values (what the description says); the plant is
    # the robot as built (AS_BUILT): its anchors and attachments off by millimetres
    init = {name: 0.0 for name in (*robot.kin_names, *robot.dyn_names)}
    projection = {"kinematic": 0.08, "dynamic": 0.12}
    others = _uncertain_sets(robot, init, projection)
    traj = _trajectory(robot, 1.0)
    scale = 1.0
    for _ in range(TRAJECTORY_TRIES):
        tr = make_trajectory(**traj)
        ts = np.arange(0.0, PERIOD_S + 1e-9, 0.02)
        x, xd, xdd = tr.sample_many(ts)
        inside = all(robot.workspace_ok(v) for v in x)
        bad = first_infeasible(robot, ts, x, xd, xdd, {"nominal": nom}, lo,
                               0.8 * hi, stride=1)
        if inside and bad is None:
            # and what `paradapt run` checks before it starts (the initial estimates and
            # the uncertainty box's corners, tensions in [u_min, u_max], Ĵᵀ from the
            # lengths the encoders read), so the derived scenario is never refused
            bad = first_infeasible(robot, ts, x, xd, xdd, others, lo, hi, stride=2,
                                   measured=robot.true_parameters())
            if bad is None:
                break
        scale *= 0.7
        traj = _trajectory(robot, scale)
    max_cond = _condition_limit(robot, traj, {"nominal": nom, **others})
    k1 = [float(K1_PER_INERTIA * v) for v in diag]
    k2 = [float(K2_PER_INERTIA * v) for v in diag]
    adaptive = {"K1": k1, "K2": k2, "delta": 100.0, "rho": 1.0, "Gamma": gamma_m,
                "gamma_k": [gamma_k] * nk}
    fixed = dict(adaptive, Gamma=[0.0] * len(gamma_m), gamma_k=[0.0] * nk)
    frame = robot.frame_size_m
    return {
        "robot": str(p), "controller": "theorem1", "gains": "default", "duration_s": 20.0,
        "rate_hz": 1000.0, "seed": 0, "backend": "sim", "tracker": "ideal",
        "estimator": "encoders_fit", "trajectory": traj, "initial_error": init,
        "projection": projection,
        # written out so that --set reaches them: the estimates are frozen in a clipped or
        # infeasible cycle only (no hold after it), no leakage; the smooth start-up
        "adaptation": {"on_saturation": "freeze", "hold_after_clip_s": 0.0,
                       "leakage_per_s": 0.0},
        "startup": {"mode": "smooth", "identify_kinematics": True, "hold_s": 0.5,
                    "ramp_s": 1.0},
        "effort": {"u_min": u_min, "u_max": u_max, "mu1": 1.0 - level, "mu2": level,
                   "limit_lo": u_min, "limit_hi": u_max},
        "sensors": {"camera_rate_hz": 100.0, "camera_noise_m": 1.0e-4, "camera_latency_s": 0.0,
                    "camera_dropout": 0.0, "encoder_ppr": 30000,
                    "drum_radius_m": float(robot.drum_radius_m[0]), "velocity_noise": 0.0,
                    "home_lengths": "measured", "home_error_m": HOME_ERROR_M,
                    "camera_latency_jitter_s": 0.0},
        "as_built": dict(AS_BUILT, deviation={}),
        "safety": {"max_error_m": float(max(0.05, 0.05 * frame)), "max_error_rad": 0.2,
                   "start_tolerance_m": 0.01, "start_tolerance_rad": 0.05,
                   "camera_stale_s": 0.05, "saturated_cycles": 1000,
                   "encoder_stale_cycles": 3,
                   "hold": "statics" if suspended else u_min, "workspace_margin": 0.05,
                   "infeasible_cycles": 50, "max_condition": max_cond,
                   "brakes": suspended, "slack_n": slack_n},
        "plant_substep_s": 1.0e-3,  # RK4 at 1 kHz: the platform modes are ~30 rad/s
        "gain_presets": {"default": {"theorem1": adaptive, "nominal": fixed, "pd": fixed,
                                     "remark1": adaptive}},
    }
