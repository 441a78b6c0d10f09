"""Robustness margins: the largest magnitude of each plant effect at which each law tracks.

For every effect named in a margins spec (a group of scenario keys: the drive train's
Coulomb friction, the cables' compliance, the robot-as-built deviation, ...) and every
law, the search finds the largest multiple of the effect's **lab value** (its value in the
lab preset, ``paradapt/scenarios/kamal_lab.yaml``) at which the law keeps the steady-state
RMS error at or below ``steady_rms_limit`` on every task axis, with no fault, on every
seed. Each run is an ordinary ``paradapt run`` through the sweep engine
(:mod:`paradapt.sweep`): the same records, the same resumption (``points/<hash>.json``),
local processes or Ray.

A margins spec (YAML)::

    base:
      robot: kamal                  # or scenario: FILE; the scenario every effect is added to
      set: {duration_s: 10.0}       # fixed overrides (dotted keys, as --set)
    lab: ../scenarios/kamal_lab.yaml    # where the effects' lab values are read
    laws:                           # a list (every plant engine) or engine -> list
      paradapt: [theorem1, nominal, pd]
      mujoco: [theorem1]
    seeds: 10                       # seeds 0..9, or a list of seeds
    multiples: [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100]   # the grid, x the lab value
    search: bisect                  # bisect | step
    steady_rms_limit: 1.0e-3        # m (rad on an orientation axis), per task axis
    effects:
      drive_coulomb:
        label: drive-train Coulomb friction
        scale: [plant.drive_coulomb]           # keys set to lab value x multiple
      cable_elasticity:
        inverse: [plant.cable_ea_n]            # keys set to lab value / multiple
        with: [plant.cable_damping_s, plant.cable_extra_length_m]   # at their lab values
      payload:
        scale: [plant.payload.mass_kg]
        set: {plant.payload.t_s: 5.0}          # fixed values (any scenario key)
        multiples: [0.3, 1, 3, 10]             # this effect's own grid

**The monotonicity assumption.** The search assumes that a law that passes at a multiple
passes at every smaller one, and that one that fails at a multiple fails at every larger
one (an effect that helps at some magnitude would break it: the margin found is then
the edge of the first failing region the search met, which is still a magnitude that
fails). Under it:

* a **level** (one multiple) passes when every seed passes, and fails at its first failing
  seed: the seeds are run in order and the level stops there (with several workers a few
  later seeds may already be running; they are spent, not counted against the level);
* ``search: step`` tests the multiples upwards and stops at the first failing one;
  ``search: bisect`` bisects the grid (the first level tested is the middle one) and stops
  when the largest passing multiple and the smallest failing one are neighbours: about
  log2(levels + 1) levels instead of up to all of them;
* the **margin** is the largest passing multiple; ``< lowest`` when the lowest fails,
  ``>= highest`` when the highest passes.

A law's **baseline** (every effect off: the base scenario) is run first on every seed; a
law that fails it has no margin to measure ("fails without the effect") and its searches
are skipped. An effect the plant engine does not model (MuJoCo refuses the plant effects
it lacks) is reported ``not modelled``: its searches on that engine are skipped.

Outputs, under ``--out``: ``margins.json`` (every search, level and verdict), ``levels.csv``
(one row per tested level), ``margins.md`` (the law x effect table), ``margins.png`` (the
plot), and the sweep engine's ``points/`` and ``runs/``. Rerunning the same spec into the
same directory replays the finished runs from ``points/`` and runs only what is missing.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from paradapt.scenario import ScenarioError, load_scenario
from paradapt.sweep import (
    Base,
    Point,
    SweepSpec,
    SweepSpecError,
    execute_points,
    parse_base,
    read_spec_file,
    scenario_hash,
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
    """None when the effect at ``multiple`` loads, builds and its plant is built on
    ``engine``; else the refusal."""
    from paradapt.experiment import build, holding_efforts, plant_effects

    ov = [*spec.base.overrides, f"plant.engine={engine}", *eff.overrides(multiple)]
    try:
        scn = load_scenario(robot=spec.base.robot, path=spec.base.scenario, overrides=ov)
        b = build(scn.__class__(**{**scn.to_dict(), "duration_s": min(scn.duration_s, 0.05)}))
    except (ScenarioError, ValueError) as exc:
        return str(exc)
    if engine == "paradapt":
        return None
    # the engine may not model this effect: build its plant (nothing is run)
    from sim_backend.engines import make_plant

    try:
        make_plant(b.plant_robot, b.plant_params, b.x_home, substep_s=scn.plant_substep_s,
                   engine=engine, effects=plant_effects(b), initial_efforts=holding_efforts(b))
    except (ValueError, NotImplementedError) as exc:
        return str(exc)
    return None


# --------------------------------------------------------------------------- the search


@dataclass(frozen=True)
class Trial:
    """One run: a law on a plant engine with one effect at one multiple, one seed.
    ``effect`` is :data:`BASELINE` (every effect off) with multiple 0."""

    engine: str
    law: str
    effect: str
    multiple: float
    seed: int


@dataclass
class Outcome:
    """What one run gave, as the search reads it."""

    passed: bool
    steady_rms: list[float]
    reason: str = ""


@dataclass
class Level:
    """One multiple of a search: the seeds' outcomes and the verdict."""

    multiple: float
    outcomes: dict[int, Outcome] = field(default_factory=dict)
    verdict: bool | None = None  # True pass, False fail, None open
    first_fail: int | None = None


class LevelSearch:
    """The search over one grid for one law and effect (a state machine).

    :meth:`wanted` says which seeds of which level to run next; :meth:`feed` takes the
    outcomes. ``bisect`` keeps ``lo`` (largest level known to pass, -1: none) and ``hi``
    (smallest known to fail, ``len(levels)``: none) and tests the middle; ``step`` tests
    upwards. A level fails at its first failing seed (in seed order) and passes when every
    seed passed.
    """

    def __init__(self, multiples: Sequence[float], seeds: Sequence[int], mode: str = "bisect"):
        if mode not in SEARCHES:
            raise ValueError(f"search={mode!r}; allowed: {', '.join(SEARCHES)}")
        self.multiples = list(multiples)
        self.seeds = list(seeds)
        self.mode = mode
        self.lo, self.hi = -1, len(self.multiples)
        self.levels: dict[int, Level] = {}
        self.current: int | None = self._next()
        self.runs = 0

    def _next(self) -> int | None:
        if self.hi - self.lo <= 1:
            return None
        return self.lo + 1 if self.mode == "step" else (self.lo + self.hi) // 2

    @property
    def done(self) -> bool:
        return self.current is None

    def wanted(self, budget: int = 1) -> list[tuple[float, int]]:
        """Up to ``budget`` (multiple, seed) pairs of the current level not yet run, in
        seed order (more than one: run in parallel, speculatively)."""
        if self.current is None:
            return []
        lv = self.levels.setdefault(self.current, Level(self.multiples[self.current]))
        todo = [s for s in self.seeds if s not in lv.outcomes]
        return [(lv.multiple, s) for s in todo[:max(1, budget)]]

    def feed(self, multiple: float, seed: int, outcome: Outcome) -> None:
        """Record one run's outcome and advance when the level is decided."""
        if self.current is None:
            return
        lv = self.levels.setdefault(self.current, Level(self.multiples[self.current]))
        if multiple != lv.multiple or seed in lv.outcomes:
            return
        lv.outcomes[seed] = outcome
        self.runs += 1
        # a level fails at its first failing seed in seed order: every earlier seed known
        for s in self.seeds:
            if s not in lv.outcomes:
                break
            if not lv.outcomes[s].passed:
                lv.verdict, lv.first_fail = False, s
                break
        else:
            lv.verdict = True
        if lv.verdict is None and any(not o.passed for o in lv.outcomes.values()):
            # a later seed failed while an earlier one is still out: the level fails
            # whatever the earlier gives (it is recorded when it arrives, not waited for)
            lv.verdict = False
            lv.first_fail = min(s for s, o in lv.outcomes.items() if not o.passed)
        if lv.verdict is None:
            return
        if lv.verdict:
            self.lo = self.current
        else:
            self.hi = self.current
        self.current = self._next()

    @property
    def margin(self) -> float | None:
        """The largest passing multiple (None: the lowest failed)."""
        return self.multiples[self.lo] if self.lo >= 0 else None

    @property
    def bounded_above(self) -> bool:
        """False when the highest multiple passed (the margin is at least it)."""
        return self.hi < len(self.multiples)


def run_search(multiples: Sequence[float], seeds: Sequence[int],
               passes: Callable[[float, int], bool], mode: str = "bisect") -> LevelSearch:
    """Search one grid with a pass/fail function of (multiple, seed), one run at a time
    (what the tests drive; the margins driver interleaves many searches)."""
    s = LevelSearch(multiples, seeds, mode)
    while not s.done:
        for m, seed in s.wanted(1):
            s.feed(m, seed, Outcome(bool(passes(m, seed)), []))
    return s


# --------------------------------------------------------------------------- the runs


def outcome_of(rec: dict[str, Any], limit: float) -> Outcome:
    """Pass: the run ended ``ok`` (no fault, no error) and its steady RMS is at most
    ``limit`` on every task axis (a NaN fails)."""
    s = rec.get("summary") or {}
    rms = [float(v) if v is not None else math.nan for v in (s.get("steady_rms_error") or [])]
    if rec.get("status") != "ok":
        return Outcome(False, rms, str(rec.get("reason") or rec.get("status")))
    if not rms or not all(math.isfinite(v) and v <= limit for v in rms):
        worst = max((v for v in rms if math.isfinite(v)), default=math.nan)
        return Outcome(False, rms, f"steady RMS {worst:.4g} > {limit:g}" if math.isfinite(worst)
                       else "steady RMS not finite")
    return Outcome(True, rms)


def trial_point(spec: MarginSpec, t: Trial, effects: dict[str, Effect], index: int) -> Point:
    """The sweep point of a trial: its overrides and the hash of its scenario."""
    ov = [*spec.base.overrides, f"plant.engine={t.engine}", f"controller={t.law}",
          f"seed={t.seed}"]
    if t.effect != BASELINE:
        ov += effects[t.effect].overrides(t.multiple)
    try:
        scn = load_scenario(robot=spec.base.robot, path=spec.base.scenario, overrides=ov)
    except ScenarioError as exc:
        raise MarginSpecError(f"{t}: {exc}") from None
    values = {"engine": t.engine, "law": t.law, "effect": t.effect, "multiple": t.multiple,
              "seed": t.seed}
    return Point(index, values, ov, scenario_hash(scn.to_dict()))


class SweepRunner:
    """Runs trials through the sweep engine (:func:`paradapt.sweep.execute_points`):
    cached in ``out/points`` by scenario hash, so identical trials of different searches
    run once and a rerun replays what finished."""

    def __init__(self, spec: MarginSpec, out: Path, engine: str = "local", jobs: int = 1,
                 address: str | None = None) -> None:
        self.spec, self.out, self.engine, self.jobs, self.address = spec, out, engine, jobs, address
        self.effects = {e.name: e for e in spec.effects}
        self.sweep = SweepSpec(spec.base, [], metrics=["steady_rms_error", "max_error", "faults"],
                               keep_logs=spec.keep_logs, source=spec.source)
        self.pool: Any = None
        self.ran = 0
        self.replayed = 0
        self.records: dict[Trial, dict[str, Any]] = {}

    def __enter__(self) -> SweepRunner:
        if self.engine == "local" and self.jobs > 1:
            from paradapt.sweep import local_pool

            self.pool = local_pool(self.jobs).__enter__()
        elif self.engine == "ray":
            import ray

            if not ray.is_initialized():
                try:
                    if self.address is None:
                        ray.init(num_cpus=max(1, self.jobs), include_dashboard=False,
                                 _node_ip_address="127.0.0.1", log_to_driver=False,
                                 configure_logging=False)
                    else:
                        ray.init(address=self.address, log_to_driver=False)
                except Exception as exc:  # noqa: BLE001 - Ray's errors are of many types
                    raise MarginSpecError(f"--engine ray: Ray could not start or connect "
                                          f"({type(exc).__name__}: {exc})") from None
                self._ray_started = True
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.pool is not None:
            self.pool.__exit__(*exc)
            self.pool = None
        if getattr(self, "_ray_started", False):
            import ray

            ray.shutdown()

    def __call__(self, trials: Sequence[Trial]) -> dict[Trial, dict[str, Any]]:
        points = [trial_point(self.spec, t, self.effects, i) for i, t in enumerate(trials)]
        recs, ran, skipped = execute_points(self.sweep, points, self.out, self.engine, self.jobs,
                                            self.address, progress=False, pool=self.pool)
        self.ran += ran
        self.replayed += skipped
        by_hash = {r["hash"]: r for r in recs}
        out = {t: by_hash[p.hash] for t, p in zip(trials, points, strict=True) if p.hash in by_hash}
        self.records.update(out)
        return out


# --------------------------------------------------------------------------- the driver


@dataclass
class SearchResult:
    """One law's search over one effect on one plant engine."""

    engine: str
    law: str
    effect: str
    status: str  # "searched" | "baseline fails" | "not modelled"
    search: LevelSearch | None = None
    reason: str = ""


@dataclass
class MarginsResult:
    """Every search, the baselines, and the run counts."""

    spec: MarginSpec
    results: list[SearchResult]
    baselines: dict[tuple[str, str], Level]
    ran: int
    replayed: int
    wall_time_s: float


def _drive(searches: Sequence[tuple[str, str, str, LevelSearch]],
           runner: Callable[[Sequence[Trial]], dict[Trial, dict[str, Any]]], limit: float,
           jobs: int, say: Callable[[str], None], what: str) -> None:
    """Run searches interleaved until every one is done: each round takes the next seed of
    every open search (more when fewer searches are open than twice ``jobs``, so the
    workers stay busy) and runs them together."""
    rounds = 0
    while True:
        open_ = [x for x in searches if not x[3].done]
        if not open_:
            return
        rounds += 1
        budget = max(1, (2 * max(1, jobs)) // len(open_))
        batch: list[Trial] = []
        owner: dict[Trial, list[LevelSearch]] = {}
        for eng, law, eff, s in open_:
            for m, seed in s.wanted(budget):
                t = Trial(eng, law, eff, m, seed)
                if t not in owner:
                    batch.append(t)
                owner.setdefault(t, []).append(s)
        recs = runner(batch)
        missing = [t for t in batch if t not in recs]
        if missing:  # the runner lost them (an interrupted run): stop, a rerun resumes
            raise KeyboardInterrupt
        for t in batch:
            for s in owner[t]:
                s.feed(t.multiple, t.seed, outcome_of(recs[t], limit))
        say(f"{what}, round {rounds}: {len(batch)} runs, {len(open_)} searches open")


def run_margins(spec: MarginSpec, out: Path, runner: Callable[[Sequence[Trial]],
                dict[Trial, dict[str, Any]]], jobs: int = 1,
                progress: Callable[[str], None] | None = None) -> MarginsResult:
    """Run every search of ``spec``, interleaved: each round asks every open search for
    its next seeds (one each, more when few searches are open, so that ``jobs`` workers
    stay busy) and runs them together through ``runner``.

    ``runner`` maps trials to their records (:class:`SweepRunner`, or a fake in tests).
    """
    t0 = time.perf_counter()
    limit = spec.limit
    results: list[SearchResult] = []

    def say(msg: str) -> None:
        if progress is not None:
            progress(msg)

    # the baselines first: every law on every engine with every effect off; a level of
    # its own (early stop at the first failing seed)
    base_searches: dict[tuple[str, str], LevelSearch] = {}
    if spec.baseline:
        for eng, laws in spec.laws.items():
            for law in laws:
                base_searches[(eng, law)] = LevelSearch([0.0], spec.seeds, "step")
        _drive([(eng, law, BASELINE, s) for (eng, law), s in base_searches.items()],
               runner, limit, jobs, say, "baselines")
    baselines = {k: s.levels[0] for k, s in base_searches.items()}
    for (eng, law), lv in baselines.items():
        say(f"baseline {law} on {eng}: {'pass' if lv.verdict else 'FAIL'}")
    searches: list[tuple[str, str, str, LevelSearch]] = []
    for eng, laws in spec.laws.items():
        for law in laws:
            for eff in spec.effects:
                refused = spec.not_modelled.get(eng, {}).get(eff.name)
                base = baselines.get((eng, law))
                if refused is not None:
                    results.append(SearchResult(eng, law, eff.name, "not modelled", reason=refused))
                elif base is not None and not base.verdict:
                    fs = base.first_fail
                    why = base.outcomes[fs].reason if fs is not None else "incomplete"
                    results.append(SearchResult(eng, law, eff.name, "baseline fails",
                                                reason=f"seed {fs}: {why}"))
                else:
                    s = LevelSearch(eff.multiples, spec.seeds, spec.search)
                    results.append(SearchResult(eng, law, eff.name, "searched", s))
                    searches.append((eng, law, eff.name, s))
    _drive(searches, runner, limit, jobs, say, "effects")
    return MarginsResult(spec, results, baselines, getattr(runner, "ran", 0),
                         getattr(runner, "replayed", 0), time.perf_counter() - t0)


# --------------------------------------------------------------------------- the outputs


def _fmt_mult(k: float) -> str:
    return f"×{k:g}"


def _fmt_value(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return f"{float(v):.3g}"


def margin_cell(r: SearchResult, eff: Effect) -> str:
    """A table cell: the margin as a multiple and in the primary key's units."""
    if r.status == "not modelled":
        return "not modelled"
    if r.status == "baseline fails":
        return "fails without it"
    s = r.search
    assert s is not None
    if s.margin is None:
        return f"< {_fmt_mult(s.multiples[0])} (< {_fmt_value(eff.value(eff.primary, s.multiples[0]))})"
    ge = "≥ " if not s.bounded_above else ""
    return f"{ge}{_fmt_mult(s.margin)} ({_fmt_value(eff.value(eff.primary, s.margin))})"


def column_name(engine: str, law: str) -> str:
    return law if engine == "paradapt" else f"{law} ({engine})"


def table_markdown(res: MarginsResult) -> str:
    """The law x effect table: one row per effect, one column per law and plant engine."""
    spec = res.spec
    cols = [(e, law) for e, laws in spec.laws.items() for law in laws]
    head = ["effect", "key (lab value)", *[column_name(e, w) for e, w in cols]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by = {(r.engine, r.law, r.effect): r for r in res.results}
    for eff in spec.effects:
        key = f"`{eff.primary}` ({_fmt_value(eff.lab[eff.primary])}"
        key += ", margin as lab / multiple)" if eff.primary in eff.inverse else ")"
        cells = [margin_cell(by[(e, w, eff.name)], eff) for e, w in cols]
        lines.append("| " + " | ".join([eff.label, key, *cells]) + " |")
    if res.baselines:
        lines += ["", "Baselines (every effect off: the base scenario):", "",
                  "| law | verdict | seeds run | worst steady RMS per axis | first failure |",
                  "|---|---|---|---|---|"]
        for (e, w), lv in res.baselines.items():
            lines.append("| " + " | ".join([column_name(e, w), _verdict(lv), str(len(lv.outcomes)),
                                            _worst_text(lv, spec.task_axes), _fail_text(lv)]) + " |")
    return "\n".join(lines) + "\n"


def _verdict(lv: Level) -> str:
    return {True: "pass", False: "fail", None: "open"}[lv.verdict]


def _worst(lv: Level, n: int) -> list[float]:
    rms = [o.steady_rms for o in lv.outcomes.values() if o.steady_rms]
    return [max((r[i] for r in rms if i < len(r) and math.isfinite(r[i])), default=math.nan)
            for i in range(n)]


def _worst_text(lv: Level, axes: Sequence[str]) -> str:
    w = _worst(lv, len(axes))
    return ", ".join(f"{a} {v * 1e3:.3g} mm" if a in ("x", "y", "z") else f"{a} {v:.3g}"
                     for a, v in zip(axes, w, strict=True))


def _fail_text(lv: Level) -> str:
    if lv.first_fail is None:
        return ""
    return f"seed {lv.first_fail}: {lv.outcomes[lv.first_fail].reason}"


def levels_markdown(res: MarginsResult) -> str:
    """Every tested level of every search: verdict, seeds run, worst steady RMS, the
    first failure (the figures behind the table)."""
    spec = res.spec
    lines = ["| effect | law | multiple | value | verdict | seeds run | worst steady RMS | "
             "first failure |", "|---|---|---|---|---|---|---|---|"]
    effects = {e.name: e for e in spec.effects}
    for r in res.results:
        if r.search is None:
            continue
        eff = effects[r.effect]
        for i in sorted(r.search.levels):
            lv = r.search.levels[i]
            lines.append("| " + " | ".join([
                eff.label, column_name(r.engine, r.law), _fmt_mult(lv.multiple),
                _fmt_value(eff.value(eff.primary, lv.multiple)), _verdict(lv),
                str(len(lv.outcomes)), _worst_text(lv, spec.task_axes),
                _fail_text(lv).replace("|", "/")]) + " |")
    return "\n".join(lines) + "\n"


def levels_rows(res: MarginsResult) -> list[dict[str, Any]]:
    """One row per tested level (and baseline): verdict, seeds run, first failing seed,
    the worst steady RMS per axis over the seeds run, the first failure's reason."""
    rows = []
    axes = res.spec.task_axes

    def row(eng: str, law: str, eff: str, lv: Level) -> dict[str, Any]:
        worst = _worst(lv, len(axes))
        ff = lv.first_fail
        d: dict[str, Any] = {"engine": eng, "law": law, "effect": eff, "multiple": lv.multiple,
                             "verdict": _verdict(lv),
                             "seeds_run": len(lv.outcomes), "first_failing_seed": ff}
        for a, w in zip(axes, worst, strict=True):
            d[f"worst_steady_rms.{a}"] = w
        d["reason"] = lv.outcomes[ff].reason if ff is not None else ""
        return d

    for (eng, law), lv in res.baselines.items():
        rows.append(row(eng, law, BASELINE, lv))
    for r in res.results:
        if r.search is None:
            continue
        for i in sorted(r.search.levels):
            rows.append(row(r.engine, r.law, r.effect, r.search.levels[i]))
    return rows


def write_outputs(res: MarginsResult, out: Path, plot: bool = True,
                  command: str | None = None) -> dict[str, Path]:
    """margins.json, levels.csv, margins.md and (``plot``) margins.png under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    spec = res.spec
    rows = levels_rows(res)
    paths: dict[str, Path] = {}
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    p = out / "levels.csv"
    with (out / ".levels.csv.tmp").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols or ["engine"], restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else (f"{v:.6g}" if isinstance(v, float) else v))
                        for k, v in r.items()})
    os.replace(out / ".levels.csv.tmp", p)
    paths["levels"] = p
    effects = {e.name: e for e in spec.effects}
    data = {
        "spec": spec.source, "lab": spec.lab, "seeds": spec.seeds, "search": spec.search,
        "steady_rms_limit": spec.limit, "laws": spec.laws,
        "runs": {"ran": res.ran, "replayed": res.replayed}, "wall_time_s": res.wall_time_s,
        "margins": [{
            "engine": r.engine, "law": r.law, "effect": r.effect, "status": r.status,
            "reason": r.reason,
            "margin_multiple": r.search.margin if r.search else None,
            "bounded_above": r.search.bounded_above if r.search else None,
            "margin_value": (effects[r.effect].value(effects[r.effect].primary, r.search.margin)
                             if r.search and r.search.margin is not None else None),
            "key": effects[r.effect].primary, "lab_value": effects[r.effect].lab[
                effects[r.effect].primary],
            "runs": r.search.runs if r.search else 0,
            "levels_tested": [r.search.multiples[i] for i in r.search.levels]  # in test order
            if r.search else []} for r in res.results],
        "baselines": [{"engine": e, "law": w, "pass": lv.verdict, "first_failing_seed":
                       lv.first_fail} for (e, w), lv in res.baselines.items()],
    }
    p = out / "margins.json"
    p.write_text(json.dumps(data, indent=1) + "\n")
    paths["json"] = p
    md = [f"# Robustness margins: {Path(spec.source).name}", ""]
    if command:
        md += [f"`{command}`", ""]
    md += [f"Largest multiple of each effect's lab value (`{Path(spec.lab).name}`) at which the "
           f"law keeps the steady RMS ≤ {_limit_text(spec)} per task axis with no fault over seeds "
           f"{_seed_text(spec.seeds)}; search `{spec.search}` over the multiples. "
           f"{res.ran} runs now, {res.replayed} replayed from points/.", "",
           table_markdown(res), "", "Every level tested:", "", levels_markdown(res)]
    p = out / "margins.md"
    p.write_text("\n".join(md))
    paths["md"] = p
    if plot:
        paths["png"] = plot_margins(res, out / "margins.png")
    return paths


def _limit_text(spec: MarginSpec) -> str:
    if spec.task_axes and all(a in ("x", "y", "z") for a in spec.task_axes):
        return f"{spec.limit * 1e3:g} mm"
    return f"{spec.limit:g} (SI: m, rad)"


def _seed_text(seeds: Sequence[int]) -> str:
    if list(seeds) == list(range(len(seeds))):
        return f"0–{len(seeds) - 1}" if len(seeds) > 1 else "0"
    return ", ".join(str(s) for s in seeds)


def plot_margins(res: MarginsResult, path: Path) -> Path:
    """One row per effect, the margin (multiple of the lab value, log scale) of each law
    and engine as a marker; an arrow where the margin is beyond the grid; the lab value
    (x1) and x3 marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = res.spec
    cols = [(e, law) for e, laws in spec.laws.items() for law in laws]
    by = {(r.engine, r.law, r.effect): r for r in res.results}
    lo = min(min(e.multiples) for e in spec.effects)
    hi = max(max(e.multiples) for e in spec.effects)
    fig, ax = plt.subplots(figsize=(9, 0.55 * len(spec.effects) + 1.8))
    markers = "osD^vP*X"
    for ci, (eng, law) in enumerate(cols):
        ys, xs, kinds = [], [], []
        for yi, eff in enumerate(spec.effects):
            r = by[(eng, law, eff.name)]
            y = yi + (ci - (len(cols) - 1) / 2) * 0.8 / max(1, len(cols))
            if r.search is None:
                if r.status == "not modelled":
                    ax.text(lo / 2.2, y, "n/m", fontsize=6, color=f"C{ci}", va="center")
                else:  # fails without the effect: a hollow marker at the left
                    ax.scatter([lo / 2], [y], marker=markers[ci % len(markers)],
                               facecolors="none", edgecolors=f"C{ci}", zorder=3)
                continue
            m = r.search.margin
            ys.append(y)
            xs.append(m if m is not None else lo / 2)
            kinds.append("<" if m is None else (">" if not r.search.bounded_above else "="))
        lbl = column_name(eng, law)
        ax.scatter(xs, ys, marker=markers[ci % len(markers)], color=f"C{ci}", label=lbl, zorder=3)
        for x, y, k in zip(xs, ys, kinds, strict=True):
            if k == ">":
                ax.annotate("", xy=(x * 2.2, y), xytext=(x, y),
                            arrowprops={"arrowstyle": "->", "color": f"C{ci}"})
            elif k == "<":
                ax.annotate("", xy=(x / 1.8, y), xytext=(x, y),
                            arrowprops={"arrowstyle": "->", "color": f"C{ci}"})
    ax.axvline(1.0, color="k", lw=1, ls="-", alpha=0.6)
    ax.axvline(3.0, color="k", lw=1, ls="--", alpha=0.6)
    ax.text(1.0, len(spec.effects) - 0.4, " lab", fontsize=8)
    ax.text(3.0, len(spec.effects) - 0.4, " 3× lab", fontsize=8)
    ax.set_xscale("log")
    ax.set_xlim(lo / 3, hi * 3)
    ax.set_yticks(range(len(spec.effects)))
    ax.set_yticklabels([e.label for e in spec.effects])
    ax.set_ylim(-0.6, len(spec.effects) - 0.2)
    ax.invert_yaxis()
    ax.set_xlabel("margin: largest multiple of the lab value passing on every seed\n"
                  "(hollow at the left: fails without the effect; n/m: not modelled; "
                  "arrow: beyond the grid)")
    ax.grid(True, axis="x", which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"steady RMS ≤ {_limit_text(spec)} per axis, no fault, seeds "
                 f"{_seed_text(spec.seeds)}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stderr_progress(msg: str) -> None:
    """A progress line on stderr."""
    sys.stderr.write(f"margins: {msg}\n")
    sys.stderr.flush()
