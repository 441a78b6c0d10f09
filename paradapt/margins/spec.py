"""The margins spec: its keys, its effects (each a group of scenario keys scaled from its lab
value), and its validation."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from paradapt.scenario import ScenarioError, load_scenario
from paradapt.sweep import (
    Base,
    SweepSpecError,
    parse_base,
    read_spec_file,
    yaml_value,
)

SPEC_KEYS = ("base", "lab", "laws", "seeds", "multiples", "search", "steady_rms_limit",
             "effects", "options")
EFFECT_KEYS = ("label", "scale", "inverse", "with", "set", "multiples")
SEARCHES = ("bisect", "step")
OPTION_KEYS = ("baseline", "keep_logs")
#: the default grid: x0.01 ... x100 of the lab value, two steps a decade
DEFAULT_MULTIPLES = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
#: most multiples a grid may have, and most seeds
MAX_LEVELS = 50
MAX_SEEDS = 1000
#: the name of the baseline "effect" (every effect off) in the records and tables
BASELINE = "baseline"


class MarginSpecError(SweepSpecError):
    """A margins spec is malformed; the message names the key and what is allowed."""


# --------------------------------------------------------------------------- the spec


@dataclass
class Effect:
    """One effect: the keys its magnitude scales and the keys set with it.

    ``lab`` holds the lab value of every key in ``scale``, ``inverse`` and ``with``. At a
    multiple k a ``scale`` key is set to lab x k (a list elementwise), an ``inverse`` key
    to lab / k (a stiffness, a bandwidth: the effect grows as the key falls), a ``with``
    key to its lab value and a ``set`` key to the given value.
    """

    name: str
    label: str
    scale: list[str]
    inverse: list[str]
    with_: list[str]
    fixed: dict[str, Any]
    lab: dict[str, Any]
    multiples: list[float]

    @property
    def primary(self) -> str:
        """The key the table gives the margin in (the first scaled key)."""
        return (self.scale or self.inverse)[0]

    def value(self, key: str, multiple: float) -> Any:
        """The value of ``key`` at ``multiple`` x the lab value."""
        lab = self.lab[key]
        if key in self.scale:
            return _mul(lab, multiple)
        if key in self.inverse:
            return _mul(lab, 1.0 / multiple)
        return lab

    def overrides(self, multiple: float) -> list[str]:
        """The ``--set`` overrides of this effect at ``multiple``."""
        keys = [*self.scale, *self.inverse, *self.with_]
        return ([f"{k}={yaml_value(self.value(k, multiple))}" for k in keys]
                + [f"{k}={yaml_value(v)}" for k, v in self.fixed.items()])


def _mul(v: Any, k: float) -> Any:
    if isinstance(v, list):
        return [_mul(x, k) for x in v]
    return float(f"{float(v) * k:.12g}")


@dataclass
class MarginSpec:
    """A validated margins spec (see the module docstring for its YAML form)."""

    base: Base
    lab: str
    laws: dict[str, list[str]]
    seeds: list[int]
    multiples: list[float]
    search: str
    limit: float
    effects: list[Effect]
    baseline: bool = True
    keep_logs: bool = False
    source: str = "<spec>"
    task_axes: tuple[str, ...] = ()
    #: engine -> effect name -> the refusal of an effect the engine does not model
    not_modelled: dict[str, dict[str, str]] = field(default_factory=dict)


def load_spec(path: str | Path, plant_engine: str | None = None,
              laws: Sequence[str] | None = None) -> MarginSpec:
    """Read and validate a margins spec file (see :func:`parse_spec`)."""
    src = Path(path)
    return parse_spec(read_spec_file(src, "margins spec"), source=str(src), base_dir=src.parent,
                      plant_engine=plant_engine, laws=laws)


def _where(source: str, key: str) -> str:
    return f"{source}: {key}"


def _str_list(v: Any, where: str) -> list[str]:
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise MarginSpecError(f"{where} must be a list of scenario keys (dotted), got {v!r}")
    return list(v)


def _multiples(v: Any, where: str) -> list[float]:
    if (not isinstance(v, list) or not 1 <= len(v) <= MAX_LEVELS
            or not all(isinstance(x, int | float) and not isinstance(x, bool)
                       and math.isfinite(x) and x > 0 for x in v)):
        raise MarginSpecError(f"{where} must be a list of 1 to {MAX_LEVELS} positive finite "
                              f"numbers (multiples of the lab value), got {v!r}")
    vals = [float(x) for x in v]
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise MarginSpecError(f"{where} must be strictly increasing, got {v!r}")
    return vals


def _lookup(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def parse_spec(data: Any, source: str = "<spec>", base_dir: Path | None = None,
               plant_engine: str | None = None,
               laws: Sequence[str] | None = None) -> MarginSpec:
    """Validate a margins spec mapping.

    Every law, and every effect at the ends of its grid, goes through the scenario
    validator and a short build before anything runs, so a bad key, a law the scenarios do
    not know or a multiple whose value is out of a key's range is refused here, naming the
    spec key. ``plant_engine`` keeps only that engine's column (``--plant-engine``);
    ``laws`` replaces the spec's law lists on every engine kept (``--laws``). The effects
    an engine other than the own plant does not model are found here too (its plant is
    built with the effect, nothing is run) and kept in ``not_modelled``.

    Raises:
        MarginSpecError: the first problem found, naming the key and what is allowed.
    """
    from sim_backend.engines import ENGINES

    if not isinstance(data, dict):
        raise MarginSpecError(f"{source}: a margins spec is a mapping with keys {list(SPEC_KEYS)}")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise MarginSpecError(f"{source}: unknown key(s) {unknown}; allowed: {list(SPEC_KEYS)}")
    base = parse_base(data.get("base"), source, base_dir)
    try:
        scn = load_scenario(robot=base.robot, path=base.scenario, overrides=base.overrides)
    except ScenarioError as exc:
        raise MarginSpecError(f"{source}: base: {exc}") from None
    base_engine = str((scn.plant or {}).get("engine", ENGINES[0]))
    from paradapt.sweep import robot_model

    task_axes = tuple(robot_model(scn.robot if base.robot is None else base.robot).task_axes)

    # the lab preset the effects' values come from
    lab_raw = data.get("lab")
    if not isinstance(lab_raw, str) or not lab_raw:
        raise MarginSpecError(f"{_where(source, 'lab')}: the scenario file the lab values are "
                              "read from (e.g. paradapt/scenarios/kamal_lab.yaml) is required")
    lab_path = Path(lab_raw)
    if not lab_path.is_absolute() and base_dir is not None and not lab_path.exists():
        lab_path = base_dir / lab_path
    try:
        lab_scn = load_scenario(path=str(lab_path.resolve()))
    except ScenarioError as exc:
        raise MarginSpecError(f"{_where(source, 'lab')}: {exc}") from None
    lab_dict = lab_scn.to_dict()

    # laws: a list for every engine, or engine -> list
    raw_laws = data.get("laws", ["theorem1", "nominal", "pd"])
    if isinstance(raw_laws, list):
        law_map = {base_engine: _str_list(raw_laws, _where(source, "laws"))}
    elif isinstance(raw_laws, dict) and raw_laws:
        law_map = {}
        for eng, lst in raw_laws.items():
            if eng not in ENGINES:
                raise MarginSpecError(f"{_where(source, 'laws')}: plant engine {eng!r} unknown; "
                                      f"allowed: {', '.join(ENGINES)}")
            law_map[str(eng)] = _str_list(lst, _where(source, f"laws.{eng}"))
    else:
        raise MarginSpecError(f"{_where(source, 'laws')} must be a list of law names or a mapping "
                              f"plant engine ({', '.join(ENGINES)}) -> list of law names")
    if plant_engine is not None:
        if plant_engine not in ENGINES:
            raise MarginSpecError(f"--plant-engine {plant_engine!r} unknown; allowed: "
                                  f"{', '.join(ENGINES)}")
        law_map = {plant_engine: law_map.get(plant_engine) or law_map.get(base_engine)
                   or next(iter(law_map.values()))}
    if laws:
        law_map = {e: list(laws) for e in law_map}
    for eng, lst in law_map.items():
        for law in lst:
            try:
                load_scenario(robot=base.robot, path=base.scenario,
                              overrides=[*base.overrides, f"controller={law}",
                                         f"plant.engine={eng}"])
            except ScenarioError as exc:
                raise MarginSpecError(f"{_where(source, 'laws')}: law {law!r} on plant engine "
                                      f"{eng!r} refused: {exc}") from None

    seeds_raw = data.get("seeds", 10)
    if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
        if not 1 <= seeds_raw <= MAX_SEEDS:
            raise MarginSpecError(f"{_where(source, 'seeds')}={seeds_raw}: allowed an integer in "
                                  f"[1, {MAX_SEEDS}] (seeds 0..N-1) or a list of seeds")
        seeds = list(range(seeds_raw))
    elif (isinstance(seeds_raw, list) and 1 <= len(seeds_raw) <= MAX_SEEDS
          and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**32
                  for s in seeds_raw) and len(set(seeds_raw)) == len(seeds_raw)):
        seeds = list(seeds_raw)
    else:
        raise MarginSpecError(f"{_where(source, 'seeds')}={seeds_raw!r}: allowed an integer in "
                              f"[1, {MAX_SEEDS}] (seeds 0..N-1) or a list of distinct seeds "
                              "in [0, 2**32 - 1]")
    multiples = _multiples(data.get("multiples", list(DEFAULT_MULTIPLES)),
                           _where(source, "multiples"))
    search = data.get("search", "bisect")
    if search not in SEARCHES:
        raise MarginSpecError(f"{_where(source, 'search')}={search!r} not allowed; allowed: "
                              f"{', '.join(SEARCHES)}")
    limit = data.get("steady_rms_limit", 1e-3)
    if (isinstance(limit, bool) or not isinstance(limit, int | float) or not math.isfinite(limit)
            or not limit > 0):
        raise MarginSpecError(f"{_where(source, 'steady_rms_limit')}={limit!r}: allowed a number "
                              "> 0 (m, or rad on an orientation axis)")
    opts = data.get("options") or {}
    if not isinstance(opts, dict) or set(opts) - set(OPTION_KEYS):
        raise MarginSpecError(f"{_where(source, 'options')}: allowed keys {list(OPTION_KEYS)}; "
                              f"got {opts!r}")

    raw_effects = data.get("effects")
    if not isinstance(raw_effects, dict) or not raw_effects:
        raise MarginSpecError(f"{_where(source, 'effects')} must be a non-empty mapping NAME: "
                              f"{{{', '.join(EFFECT_KEYS)}}}")
    effects = []
    for name, raw in raw_effects.items():
        effects.append(_parse_effect(str(name), raw, lab_dict, multiples, source))
    spec = MarginSpec(base, str(lab_path.resolve()), law_map, seeds, multiples, search,
                      float(limit), effects, bool(opts.get("baseline", True)),
                      bool(opts.get("keep_logs", False)), source, task_axes)
    for eng in law_map:
        for eff in effects:
            for k in (eff.multiples[0], eff.multiples[-1]):
                reason = _check_effect(spec, eng, eff, k)
                if reason is not None and eng != ENGINES[0]:
                    spec.not_modelled.setdefault(eng, {})[eff.name] = reason
                    break
                if reason is not None:
                    raise MarginSpecError(f"{_where(source, f'effects.{eff.name}')} at x{k:g} "
                                          f"refused: {reason}")
    return spec


def _parse_effect(name: str, raw: Any, lab: dict[str, Any], multiples: list[float],
                  source: str) -> Effect:
    where = _where(source, f"effects.{name}")
    if name == BASELINE:
        raise MarginSpecError(f"{where}: the name {BASELINE!r} is reserved (every effect off)")
    if not isinstance(raw, dict):
        raise MarginSpecError(f"{where} must be a mapping with keys {list(EFFECT_KEYS)}")
    unknown = sorted(set(raw) - set(EFFECT_KEYS))
    if unknown:
        raise MarginSpecError(f"{where}: unknown key(s) {unknown}; allowed: {list(EFFECT_KEYS)}")
    scale = _str_list(raw.get("scale", []), f"{where}.scale")
    inverse = _str_list(raw.get("inverse", []), f"{where}.inverse")
    with_ = _str_list(raw.get("with", []), f"{where}.with")
    if not scale and not inverse:
        raise MarginSpecError(f"{where}: give the keys its magnitude scales: scale (lab value x "
                              "multiple) and/or inverse (lab value / multiple)")
    fixed = raw.get("set") or {}
    if not isinstance(fixed, dict):
        raise MarginSpecError(f"{where}.set must be a mapping KEY: VALUE")
    labv: dict[str, Any] = {}
    for key in [*scale, *inverse, *with_]:
        try:
            v = _lookup(lab, key)
        except KeyError:
            raise MarginSpecError(f"{where}: key {key!r} is not in the lab scenario (a scenario "
                                  "key, dotted, e.g. plant.drive_coulomb)") from None
        nums = v if isinstance(v, list) else [v]
        if not nums or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in nums):
            raise MarginSpecError(f"{where}: the lab value of {key!r} is {v!r}: a number or a "
                                  "list of numbers is needed to scale it")
        if key in [*scale, *inverse] and not any(float(x) != 0 for x in nums):
            raise MarginSpecError(f"{where}: the lab value of {key!r} is 0: nothing to scale "
                                  "(set it in the lab scenario)")
        if key in inverse and not all(float(x) > 0 for x in nums):
            raise MarginSpecError(f"{where}: inverse key {key!r} needs a lab value > 0, got {v!r}")
        labv[key] = v
    mult = (_multiples(raw["multiples"], f"{where}.multiples") if "multiples" in raw
            else list(multiples))
    label = raw.get("label", name.replace("_", " "))
    return Effect(name, str(label), scale, inverse, with_, dict(fixed), labv, mult)


def _check_effect(spec: MarginSpec, engine: str, eff: Effect, multiple: float) -> str | None:
    """None when the effect at ``multiple`` loads and builds on ``engine`` (the build
    includes its plant on MuJoCo, which refuses what it does not model); else the
    refusal. Nothing is run."""
    from paradapt.experiment import build

    ov = [*spec.base.overrides, f"plant.engine={engine}", *eff.overrides(multiple)]
    try:
        scn = load_scenario(robot=spec.base.robot, path=spec.base.scenario, overrides=ov)
        build(scn.__class__(**{**scn.to_dict(), "duration_s": min(scn.duration_s, 0.05)}))
    except (ScenarioError, ValueError) as exc:
        return str(exc)
    return None
