"""Robustness sweeps: many ordinary runs over axes of scenario keys, resumable, in parallel.

A sweep spec (YAML) names a base scenario, the axes to vary, the design that combines
them, and the metrics to tabulate::

    base:
      robot: kamal                  # or scenario: FILE (a scenario YAML)
      set: {duration_s: 10}         # fixed overrides, any scenario key (dotted)
    axes:
      controller: [theorem1, nominal]                        # a list of values
      initial_error.default_kin: {range: [0.0, 0.2], num: 5}  # evenly spaced, ends included
      seed: {range: [0, 19], step: 1}                         # integers 0..19
      sensors.camera_noise_m: {uniform: [0.0, 5.0e-4], draws: 4}   # random draws (seeded)
    design: cartesian               # cartesian | lhs | random
    samples: 50                     # lhs / random: number of sampled points
    cross: [controller, seed]       # lhs / random: axes crossed with the sampled points
    seed: 0                         # seed of every random draw of the design
    metrics: [steady_rms_error, max_error, saturations, estimates.c]
    options: {plots: false, keep_logs: false}

Axis forms: a list; ``{range: [lo, hi], num: N}`` (linspace, both ends included);
``{range: [lo, hi], step: S}`` (lo, lo + S, ... <= hi; integers when lo, hi and S are);
``{uniform: [lo, hi], draws: N}``, ``{loguniform: [lo, hi], draws: N}``,
``{choice: [a, b, ...], draws: N}`` (random draws from the spec's ``seed``).
In a Cartesian design every axis contributes its values (random axes their draws) and
the points are their product. In an ``lhs`` (Latin hypercube) or ``random`` design,
``samples`` points are drawn: a continuous axis (``range`` without num/step, ``uniform``,
``loguniform``) over its interval, a discrete one (list, ``choice``, ``range`` with
num/step) over its values, stratified in LHS; the axes named in ``cross`` are not sampled
but crossed (Cartesian product) with the sampled points ("20 seeds each").

Each point is an ordinary ``paradapt run`` — the same argument parser, scenario loader,
validator, runner and summary — with the point's values given as ``--set KEY=VALUE``.
Options may turn off what a sweep does not read (the PNG plots; ``keep_logs: false``
deletes each run's ``log.csv`` once its summary is written), never the code path.

Results go to the output directory:

* ``points/<hash>.json`` — one file per finished point, written atomically
  (temporary file + rename). The hash is of the full scenario as it runs (base, overrides
  and axis values resolved), so a rerun of the same spec skips every finished point
  (resumption), and a changed base reruns everything. A point whose run ended in a
  supervised fault or raised an error is finished too (its reason is recorded); rerun
  those with ``--retry-failed``. A point interrupted by Ctrl-C/SIGTERM is not recorded.
* ``runs/<hash>/`` — the run's own directory (summary.json, scenario.yaml, run.json).
* ``results.csv`` (and ``results.parquet`` with ``--format parquet|both``, needs pyarrow)
  — one row per point in design order: ``index``, ``hash``, the axis values, ``status``
  (``ok`` | ``fault`` | ``error``), ``exit_status``, ``reason``, ``wall_time_s``, then
  every metric; a list metric gives one column per task axis (``steady_rms_error.x``)
  plus ``.max`` over the axes, a mapping one column per entry (``estimates.c``).
* ``plots/`` — per numeric axis: the distributions of steady RMS and max error (box
  plots per axis value, or per bin for sampled axes; the error is the max over task
  axes), and the failure and saturation rates (fraction of runs with a fault/error, with
  at least one saturated cycle) against the axis; one series per value of
  ``options.group_by`` (e.g. controller).

Engines: ``local`` (default) runs the points in a pool of local processes (``--jobs``,
default the CPU count); ``ray`` runs each point as a Ray task (see
:func:`run_points_ray`). Both return the same records; the table differs only in
``wall_time_s``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hal.yamlfile import YamlFileError, load_file
from paradapt.scenario import ScenarioError, load_scenario

DESIGNS = ("cartesian", "lhs", "random")
ENGINES = ("local", "ray")
FORMATS = ("csv", "parquet", "both")
SPEC_KEYS = ("base", "axes", "design", "samples", "cross", "seed", "metrics", "options")
BASE_KEYS = ("robot", "scenario", "set")
OPTION_KEYS = ("plots", "keep_logs", "group_by")
#: metrics tabulated when a spec names none
DEFAULT_METRICS = ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae",
                   "tension_min_n", "tension_max_n", "saturations", "estimates")
#: exit statuses of an interrupted run (Ctrl-C, SIGTERM, SIGHUP): such a point is not finished
INTERRUPTED = (130, 143, 129)
#: CPUs and memory one point declares as a Ray task (a 20 s Kamal-ol-molk run peaks
#: below 300 MB resident; the Diamond's below 350 MB; see docs/guides/sweeps.md)
TASK_NUM_CPUS = 1
TASK_MEMORY_BYTES = 512 * 1024 * 1024


class SweepSpecError(ScenarioError):
    """A sweep or tune spec is malformed; the message names the key and what is allowed."""


# --------------------------------------------------------------------------- the spec


@dataclass
class Axis:
    """One axis: a scenario key and how its values are produced."""

    key: str
    kind: str  # "values" | "range" | "uniform" | "loguniform" | "choice"
    values: list[Any] = field(default_factory=list)  # list / range(num|step) / choice pool
    lo: float = 0.0
    hi: float = 0.0
    draws: int = 0
    integer: bool = False

    @property
    def continuous(self) -> bool:
        """Sampled over an interval in lhs / random designs (not over listed values)."""
        return self.kind in ("uniform", "loguniform") or (self.kind == "range" and not self.values)

    def extremes(self) -> list[Any]:
        """The values that bound this axis (validated before anything runs)."""
        if self.kind in ("values", "choice") or (self.kind == "range" and self.values):
            return list(self.values)
        return [self.lo, self.hi]

    def grid(self, rng: np.random.Generator) -> list[Any]:
        """The values this axis contributes to a Cartesian design."""
        if self.kind in ("values",) or (self.kind == "range" and self.values):
            return list(self.values)
        if self.kind == "range":
            raise SweepSpecError(f"axis {self.key!r}: a range in a cartesian design needs "
                                 "num or step (or use design: lhs / random)")
        return [self.sample(float(u)) for u in rng.random(self.draws)]

    def sample(self, u: float) -> Any:
        """The value at quantile u in [0, 1) of this axis."""
        if self.continuous:
            if self.kind == "loguniform":
                return _clean(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
            v = self.lo + u * (self.hi - self.lo)
            return int(math.floor(v)) if self.integer else _clean(v)
        pool = self.values
        return pool[min(int(u * len(pool)), len(pool) - 1)]


@dataclass
class Base:
    """The base scenario: a robot's shipped file or a scenario file, plus fixed overrides."""

    robot: str | None = None
    scenario: str | None = None
    overrides: list[str] = field(default_factory=list)


@dataclass
class SweepSpec:
    """A validated sweep spec (see the module docstring for the YAML form)."""

    base: Base
    axes: list[Axis]
    design: str = "cartesian"
    samples: int = 0
    cross: list[str] = field(default_factory=list)
    seed: int = 0
    metrics: list[str] = field(default_factory=lambda: list(DEFAULT_METRICS))
    plots: bool = False
    keep_logs: bool = False
    group_by: str | None = None
    source: str = "<spec>"


@dataclass
class Point:
    """One run of a sweep: its position in the design, axis values, overrides and hash."""

    index: int
    values: dict[str, Any]
    overrides: list[str]
    hash: str


#: most points a sweep may have unless ``--max-points`` raises it (each point is one run)
MAX_POINTS = 10_000


def load_spec(path: str | Path, max_points: int = MAX_POINTS) -> SweepSpec:
    """Read and validate a sweep spec file (see :func:`parse_spec`)."""
    src = Path(path)
    return parse_spec(read_spec_file(src, "sweep spec"), source=str(src), base_dir=src.parent,
                      max_points=max_points)


def axis_size(ax: Axis) -> int:
    """How many values ``ax`` contributes to a Cartesian product (0: none, continuous)."""
    if ax.kind in ("values",) or (ax.kind == "range" and ax.values):
        return len(ax.values)
    if ax.kind == "range":
        return 0
    return ax.draws


def design_size(axes: Sequence[Axis], design: str, samples: int, cross: Sequence[str]) -> int:
    """The number of points the design will have, computed from the spec alone (nothing
    is built): the product of the axis sizes (cartesian), or samples times the product of
    the crossed axes' sizes (lhs / random)."""
    if design == "cartesian":
        return math.prod(axis_size(a) for a in axes)
    return samples * math.prod(axis_size(a) for a in axes if a.key in cross)


def read_spec_file(path: Path, what: str) -> Any:
    """A sweep or tune spec's YAML, read as strictly as scenario files are.

    The project's reader (:mod:`hal.yamlfile`): UTF-8 text only, a key given twice is
    refused with both lines, ``1e3`` is a number. Raises :class:`SweepSpecError`.
    """
    try:
        return load_file(path, what)
    except YamlFileError as exc:
        raise SweepSpecError(str(exc)) from None


def parse_base(data: Any, source: str, base_dir: Path | None = None) -> Base:
    """The ``base`` section: robot or scenario file, and ``set`` overrides (a mapping)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SweepSpecError(f"{source}: base must be a mapping with keys {list(BASE_KEYS)}")
    unknown = sorted(set(data) - set(BASE_KEYS))
    if unknown:
        raise SweepSpecError(f"{source}: unknown key(s) {unknown} in base; allowed: {list(BASE_KEYS)}")
    robot = data.get("robot")
    if isinstance(robot, str) and robot.lower().endswith((".yaml", ".yml")):
        rp = Path(robot)  # a description file: relative to the spec, like a scenario file
        if not rp.is_absolute() and base_dir is not None and not rp.exists():
            rp = base_dir / rp
        robot = str(rp.resolve())
    scn = data.get("scenario")
    if scn is not None:
        p = Path(str(scn))
        if not p.is_absolute() and base_dir is not None and not p.exists():
            p = base_dir / p
        scn = str(p.resolve())
    sets = data.get("set") or {}
    if not isinstance(sets, dict):
        raise SweepSpecError(f"{source}: base.set must be a mapping KEY: VALUE")
    return Base(robot=robot, scenario=scn,
                overrides=[f"{k}={yaml_value(v)}" for k, v in sets.items()])


def parse_spec(data: Any, source: str = "<spec>", base_dir: Path | None = None,
               max_points: int = MAX_POINTS) -> SweepSpec:
    """Validate a spec mapping: every axis key and its bounding values go through the
    scenario validator, so a bad key or a range outside what a scenario allows is refused
    here, naming the axis, before any run starts. The design's size is computed first
    and refused above ``max_points`` before any point is built or validated.

    Raises:
        SweepSpecError: the first problem found, naming the key and what is allowed.
    """
    if not isinstance(data, dict):
        raise SweepSpecError(f"{source}: a sweep spec is a mapping with keys {list(SPEC_KEYS)}")
    unknown = sorted(set(data) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"{source}: unknown key(s) {unknown}; allowed: {list(SPEC_KEYS)}")
    base = parse_base(data.get("base"), source, base_dir)
    try:
        load_scenario(robot=base.robot, path=base.scenario, overrides=base.overrides)
    except ScenarioError as exc:
        raise SweepSpecError(f"{source}: base: {exc}") from None
    raw_axes = data.get("axes") or {}
    if not isinstance(raw_axes, dict) or not raw_axes:
        raise SweepSpecError(f"{source}: axes must be a non-empty mapping KEY: values")
    axes = [parse_axis(str(k), v) for k, v in raw_axes.items()]
    design = data.get("design", "cartesian")
    if design not in DESIGNS:
        raise SweepSpecError(f"design={design!r} not allowed; allowed: {', '.join(DESIGNS)}")
    samples = data.get("samples", 0)
    cross = list(data.get("cross") or [])
    names = [a.key for a in axes]
    for c in cross:
        if c not in names:
            raise SweepSpecError(f"cross names {c!r}, which is not an axis; axes: {names}")
    if design == "cartesian":
        if cross:
            raise SweepSpecError("cross applies to lhs / random designs (a cartesian design "
                                 "crosses every axis already)")
    elif not isinstance(samples, int) or isinstance(samples, bool) or not 1 <= samples <= 1_000_000:
        raise SweepSpecError(f"samples={samples!r}: a {design} design needs samples, an integer "
                             "in [1, 1000000]")
    if design == "cartesian":
        for a in axes:
            if a.kind == "range" and not a.values:
                a.grid(np.random.default_rng(0))  # the refusal: a range needs num or step
    size = design_size(axes, design, int(samples or 0), cross)
    if size > max_points:
        raise SweepSpecError(f"{source}: the {design} design has {size:.4g} points; allowed at "
                             f"most {max_points} (--max-points N raises the limit; each point "
                             "is one run)")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**32:
        raise SweepSpecError(f"seed={seed!r} must be an integer in [0, 2**32 - 1]")
    metrics = data.get("metrics") or list(DEFAULT_METRICS)
    if not isinstance(metrics, list):
        raise SweepSpecError("metrics must be a list of summary.json keys")
    robot = load_scenario(robot=base.robot, path=base.scenario, overrides=base.overrides).robot
    for m in metrics:
        check_metric(str(m), robot)
    opts = data.get("options") or {}
    if not isinstance(opts, dict) or set(opts) - set(OPTION_KEYS):
        raise SweepSpecError(f"options: allowed keys {list(OPTION_KEYS)}; got {opts!r}")
    group_by = opts.get("group_by")
    if group_by is not None and group_by not in names:
        raise SweepSpecError(f"options.group_by={group_by!r} is not an axis; axes: {names}")
    spec = SweepSpec(base, axes, design, int(samples or 0), cross, int(seed),
                     [str(m) for m in metrics], bool(opts.get("plots", False)),
                     bool(opts.get("keep_logs", False)), group_by, source)
    for ax in axes:
        check_axis(spec.base, ax)
    return spec


def parse_axis(key: str, raw: Any) -> Axis:
    """One axis from its YAML form (a list, or a mapping: range / uniform / ...)."""
    where = f"axis {key!r}"
    if isinstance(raw, list):
        if not raw:
            raise SweepSpecError(f"{where}: empty list of values")
        return Axis(key, "values", values=list(raw))
    if not isinstance(raw, dict):
        raise SweepSpecError(f"{where}: expected a list of values or a mapping with one of "
                             "range, uniform, loguniform, choice")
    forms = [f for f in ("range", "uniform", "loguniform", "choice") if f in raw]
    if len(forms) != 1:
        raise SweepSpecError(f"{where}: give exactly one of range, uniform, loguniform, choice "
                             f"(got {sorted(raw)})")
    form = forms[0]
    extra = sorted(set(raw) - {form, "num", "step", "draws"})
    if extra:
        raise SweepSpecError(f"{where}: unknown key(s) {extra}; allowed with {form}: "
                             + ("num or step" if form == "range" else "draws"))
    if form == "choice":
        pool = raw["choice"]
        if not isinstance(pool, list) or not pool:
            raise SweepSpecError(f"{where}: choice needs a non-empty list")
        return Axis(key, "choice", values=list(pool), draws=_count(raw, "draws", where))
    bounds = raw[form]
    if (not isinstance(bounds, list) or len(bounds) != 2
            or not all(isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b)
                       for b in bounds)):
        raise SweepSpecError(f"{where}: {form} needs [lo, hi], two finite numbers; got {bounds!r}")
    lo, hi = bounds
    if not lo <= hi:
        raise SweepSpecError(f"{where}: {form} [{lo}, {hi}] has lo > hi")
    if form == "loguniform" and lo <= 0:
        raise SweepSpecError(f"{where}: loguniform needs 0 < lo <= hi; got [{lo}, {hi}]")
    if form != "range":
        return Axis(key, form, lo=float(lo), hi=float(hi), draws=_count(raw, "draws", where))
    integer = isinstance(lo, int) and isinstance(hi, int)
    if "num" in raw and "step" in raw:
        raise SweepSpecError(f"{where}: give num or step, not both")
    if "num" in raw:
        num = _count(raw, "num", where)
        vals = [_clean(float(v)) for v in np.linspace(lo, hi, num)]
        if integer and all(float(v).is_integer() for v in vals):
            vals = [int(v) for v in vals]
        return Axis(key, "range", values=vals, lo=lo, hi=hi)
    if "step" in raw:
        step = raw["step"]
        if not isinstance(step, int | float) or isinstance(step, bool) or not step > 0:
            raise SweepSpecError(f"{where}: step={step!r} must be a number > 0")
        n = int(math.floor((hi - lo) / step + 1e-9)) + 1
        if n > 1_000_000:
            raise SweepSpecError(f"{where}: range/step gives {n} values; allowed <= 1000000")
        if integer and isinstance(step, int):
            vals = list(range(int(lo), int(hi) + 1, int(step)))
        else:
            vals = [_clean(lo + i * step) for i in range(n)]
        return Axis(key, "range", values=vals, lo=lo, hi=hi)
    return Axis(key, "range", lo=lo, hi=hi, integer=integer)


def _count(raw: dict[str, Any], key: str, where: str) -> int:
    v = raw.get(key)
    if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= 1_000_000:
        raise SweepSpecError(f"{where}: {key}={v!r} must be an integer in [1, 1000000]")
    return v


def check_axis(base: Base, ax: Axis) -> None:
    """Run the axis's bounding values through the scenario validator and the build
    (which checks what only the robot knows, e.g. initial_error parameter names)."""
    from paradapt.experiment import build

    for v in ax.extremes():
        try:
            scn = load_scenario(robot=base.robot, path=base.scenario,
                                overrides=[*base.overrides, f"{ax.key}={yaml_value(v)}"])
            # a short build: the same checks, without sampling a long trajectory
            build(scn.__class__(**{**scn.to_dict(), "duration_s": min(scn.duration_s, 0.05)}))
        except (ScenarioError, ValueError) as exc:
            raise SweepSpecError(f"axis {ax.key!r}: value {v!r} refused: {exc}") from None


def robot_model(robot: str) -> Any:
    """The model of a sweep's robot: a registered name or a description file."""
    from paradapt.robotfile import RobotFileError, is_robot_file, load_robot

    if is_robot_file(robot):
        try:
            return load_robot(robot)
        except RobotFileError as exc:
            raise SweepSpecError(str(exc)) from None
    from control.robots import get_robot

    return get_robot(robot)


def check_metric(metric: str, robot: str) -> None:
    """A metric is a summary.json key, or ``key.entry`` into one of its mappings."""
    from paradapt.experiment import SUMMARY_KEYS

    head, _, tail = metric.partition(".")
    if head not in SUMMARY_KEYS:
        raise SweepSpecError(f"metric {metric!r}: not a summary.json key; allowed: "
                             f"{', '.join(SUMMARY_KEYS)} (or KEY.ENTRY into a mapping)")
    if tail and head in ("estimates", "initial_estimates", "true_parameters"):
        r = robot_model(robot)
        names = list(r.kin_names + r.dyn_names)
        if tail not in names:
            raise SweepSpecError(f"metric {metric!r}: {robot} has no parameter {tail!r}; "
                                 f"parameters: {names}")


# --------------------------------------------------------------------------- the design


def design_points(spec: SweepSpec) -> list[Point]:
    """Every point of the design, in a fixed order, each validated and hashed.

    Raises:
        SweepSpecError: a combination of values the scenario validator refuses (naming
            the point's values).
    """
    rng = np.random.default_rng(spec.seed)
    keys = [a.key for a in spec.axes]
    combos: list[dict[str, Any]]
    if spec.design == "cartesian":
        grids = [a.grid(rng) for a in spec.axes]
        combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*grids)]
    else:
        sampled = [a for a in spec.axes if a.key not in spec.cross]
        crossed = [a for a in spec.axes if a.key in spec.cross]
        n, d = spec.samples, len(sampled)
        if spec.design == "lhs":
            u = np.empty((n, d))
            for j in range(d):  # one stratum per sample, strata shuffled per axis
                u[:, j] = (rng.permutation(n) + rng.random(n)) / n
        else:
            u = rng.random((n, d))
        base_pts = [{a.key: a.sample(float(u[i, j])) for j, a in enumerate(sampled)}
                    for i in range(n)]
        cross_grids = [a.grid(rng) for a in crossed]
        combos = []
        for bp in base_pts:
            for vals in itertools.product(*cross_grids):
                c = dict(bp)
                c.update(zip([a.key for a in crossed], vals, strict=True))
                combos.append({k: c[k] for k in keys})
    points = []
    for i, combo in enumerate(combos):
        ov = [*spec.base.overrides, *(f"{k}={yaml_value(v)}" for k, v in combo.items())]
        try:
            scn = load_scenario(robot=spec.base.robot, path=spec.base.scenario, overrides=ov)
        except ScenarioError as exc:
            raise SweepSpecError(f"point {i} {combo}: {exc}") from None
        points.append(Point(i, combo, ov, scenario_hash(scn.to_dict())))
    return points


def scenario_hash(scn: dict[str, Any]) -> str:
    """16 hex digits of the SHA-256 of the scenario as it runs (canonical JSON)."""
    text = json.dumps(scn, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def yaml_value(v: Any) -> str:
    """``v`` as a YAML flow value that :func:`paradapt.scenario.load_scenario`'s ``--set``
    parser reads back as the same value (floats always with a dot: YAML 1.1 reads
    ``1e-05`` as a string)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        r = repr(v)
        if "e" in r and "." not in r.split("e")[0]:
            m, e = r.split("e")
            r = f"{m}.0e{e}"
        return r
    if isinstance(v, list | tuple):
        return "[" + ", ".join(yaml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {yaml_value(x)}" for k, x in v.items()) + "}"
    if v is None:
        return "null"
    return json.dumps(str(v))


def _clean(v: float) -> float:
    """Round off the last bits of float arithmetic (0.30000000000000004 -> 0.3)."""
    return float(f"{v:.12g}")


# --------------------------------------------------------------------------- one point


def run_point(task: dict[str, Any]) -> dict[str, Any]:
    """Run one point as ``paradapt run`` does and return its record (never raises for a
    failed run: a fault or an error is recorded with its reason).

    ``task``: ``robot``, ``scenario`` (base), ``overrides``, ``out`` (run directory),
    ``plots``, ``keep_logs``, ``index``, ``hash``, ``values``, and ``points_dir`` (when
    given, the record is also written there, atomically, by the worker itself).
    """
    from paradapt.cli import ConfigError, build_parser
    from paradapt.commands.run import execute

    # --overwrite: a point runs again only when it has no record (interrupted, or its
    # record removed), so what its directory holds is stale and is emptied first
    argv = ["run", "--quiet", "--out", str(task["out"]), "--overwrite"]
    if task.get("robot"):
        argv += ["--robot", str(task["robot"])]
    if task.get("scenario"):
        argv += ["--scenario", str(task["scenario"])]
    for ov in task["overrides"]:
        argv += ["--set", ov]
    if not task.get("plots"):
        argv.append("--no-plots")
    rec: dict[str, Any] = {"index": task["index"], "hash": task["hash"], "values": task["values"]}
    t0 = time.perf_counter()
    try:
        args = build_parser().parse_args(argv)
        t0 = time.perf_counter()  # the run's own time, not the worker's first imports
        status, summary = execute(args)
        summary.pop("_out", None)
        faults = list(summary.get("faults") or [])
        rec.update(status="fault" if faults else "ok", exit_status=status,
                   reason="; ".join(faults), summary=summary)
    except (ConfigError, ScenarioError, ValueError, ArithmeticError, RuntimeError, OSError,
            KeyError, IndexError, TypeError, AssertionError) as exc:
        status = 2 if isinstance(exc, ConfigError | ScenarioError) else 1
        rec.update(status="error", exit_status=status, reason=f"{type(exc).__name__}: {exc}",
                   summary={})
    rec["wall_time_s"] = time.perf_counter() - t0
    if rec["exit_status"] in INTERRUPTED:
        rec["status"] = "interrupted"
        return rec
    if not task.get("keep_logs", False):
        log = Path(task["out"]) / "log.csv"
        if log.exists():
            log.unlink()
    if task.get("points_dir"):
        write_record(Path(task["points_dir"]), rec)
    return rec


def write_record(points_dir: Path, rec: dict[str, Any]) -> Path:
    """Write a point's record as ``<hash>.json`` atomically (temporary file + rename)."""
    points_dir.mkdir(parents=True, exist_ok=True)
    dst = points_dir / f"{rec['hash']}.json"
    tmp = points_dir / f".{rec['hash']}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(rec, indent=1, default=str) + "\n")
    os.replace(tmp, dst)
    return dst


def read_records(points_dir: Path) -> dict[str, dict[str, Any]]:
    """The finished points' records by hash (unreadable or partial files are ignored:
    the atomic write means they can only be foreign files)."""
    out: dict[str, dict[str, Any]] = {}
    if not points_dir.is_dir():
        return out
    for p in points_dir.glob("*.json"):
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(rec, dict) and rec.get("hash") == p.stem:
            out[p.stem] = rec
    return out


# --------------------------------------------------------------------------- engines


#: prctl(2) option: the signal the kernel sends this process when its parent dies
_PR_SET_PDEATHSIG = 1


def _worker_init(parent_pid: int) -> None:
    """A pool worker leaves Ctrl-C to the sweep (which stops handing out points; the run
    a worker is in finishes and is recorded), and dies with the sweep: on Linux the kernel
    sends it SIGKILL when the process that started it ends, however it ends (a ``kill
    -9`` or an out-of-memory kill of the sweep would otherwise leave the workers running
    their points, holding CPUs and writing into the directory a rerun uses). A point
    killed so leaves no record (records are written atomically) and is run again by the
    rerun. Elsewhere the workers end after their current point, when they find the
    sweep's queue closed."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            return
        if os.getppid() != parent_pid:  # the sweep ended before the request took effect
            os._exit(1)


def local_pool(jobs: int) -> Any:
    """A pool of ``jobs`` spawned worker processes (a clean interpreter each, reused
    across points; Ctrl-C is left to the driver; each dies with the driver). A context
    manager."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))


def run_points_local(tasks: Sequence[dict[str, Any]], jobs: int,
                     on_result: Callable[[dict[str, Any]], None], pool: Any = None) -> None:
    """Run the tasks in ``jobs`` local worker processes (or in ``pool``, a
    :func:`local_pool` kept across calls), calling ``on_result`` as each finishes."""
    if jobs <= 1 and pool is None:
        for t in tasks:
            on_result(run_point(t))
        return
    import contextlib
    from concurrent.futures import FIRST_COMPLETED, wait

    with contextlib.nullcontext(pool) if pool is not None else local_pool(jobs) as ex:
        pending = {ex.submit(run_point, t) for t in tasks}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    on_result(f.result())
        except BaseException:
            for f in pending:
                f.cancel()
            raise


def check_engine(engine: str, address: str | None, fmt: str = "csv",
                 out: Path | None = None) -> None:
    """Everything about the engine, the table format and the output directory that can be
    checked before a directory or a process exists (``sweep`` and ``tune`` call it first).

    ``--engine ray`` needs Ray installed; ``--address`` is ``auto`` (a cluster must be
    running on this node: ``ray start`` wrote its address, or ``RAY_ADDRESS`` is set),
    ``ray://HOST:PORT`` (needs Ray's client extra, ``grpc``), or ``HOST:PORT``.

    Raises:
        SweepSpecError: naming the option and what is allowed.
    """
    if engine not in ENGINES:
        raise SweepSpecError(f"--engine {engine!r} unknown; allowed: {', '.join(ENGINES)}")
    if fmt not in FORMATS:
        raise SweepSpecError(f"--format {fmt!r} unknown; allowed: {', '.join(FORMATS)}")
    if fmt != "csv":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise SweepSpecError(f"--format {fmt} needs pyarrow: pip install 'paradapt[parquet]'") from None
    if address is not None and engine != "ray":
        raise SweepSpecError("--address applies to --engine ray")
    if engine == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise SweepSpecError("--engine ray needs Ray: pip install 'paradapt[cluster]'")
        if address is not None:
            _check_ray_address(address)
    if out is not None:
        from paradapt.inputs import InputError, check_output_dir

        try:
            check_output_dir(out, "--out")
        except InputError as exc:
            raise SweepSpecError(str(exc)) from None


def _check_ray_address(address: str) -> None:
    import importlib.util
    import re

    allowed = "allowed: auto, ray://HOST:PORT or HOST:PORT"
    if address == "auto":
        if not os.environ.get("RAY_ADDRESS") and not Path("/tmp/ray/ray_current_cluster").is_file():
            raise SweepSpecError("--address auto: no Ray cluster is running on this node (start "
                                 "one with `ray start --head`, or omit --address for a private "
                                 "local instance)")
        return
    m = re.fullmatch(r"(ray://)?([A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):([0-9]{1,5})", address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise SweepSpecError(f"--address {address[:200]!r}: not a Ray address; {allowed} "
                             "(port 1-65535)")
    if m.group(1) and importlib.util.find_spec("grpc") is None:
        raise SweepSpecError(f"--address {address}: ray:// needs Ray's client extra: "
                             "pip install 'ray[client]'")


def run_points_ray(tasks: Sequence[dict[str, Any]], address: str | None, jobs: int,
                   on_result: Callable[[dict[str, Any]], None]) -> None:
    """Run each task as a Ray task and stream the records back with ``ray.wait``.

    Each task declares ``num_cpus=1`` and :data:`TASK_MEMORY_BYTES` of memory, so Ray
    places no more runs on a node than it has CPUs and memory for; ``max_retries=3``
    reruns a task whose worker process or node died (Ray's semantics: system failures are
    retried, an exception raised by the task is not; :func:`run_point` records a failed
    run as a value, so a failed run is never retried, it is a result). ``address``:
    ``None`` starts a private local Ray instance with ``jobs`` CPUs on the loopback
    interface, no dashboard; ``auto`` joins the cluster this node belongs to;
    ``ray://HOST:PORT`` connects through Ray Client.
    """
    try:
        import ray
    except ImportError:
        raise SweepSpecError("--engine ray needs Ray: pip install 'paradapt[cluster]'") from None
    started = False
    if not ray.is_initialized():
        try:
            if address is None:
                ray.init(num_cpus=max(1, jobs), include_dashboard=False,
                         _node_ip_address="127.0.0.1", log_to_driver=False,
                         configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except Exception as exc:  # noqa: BLE001 - Ray's errors are of many types
            from hal.yamlfile import clip

            raise SweepSpecError(f"--engine ray{' --address ' + address if address else ''}: "
                                 f"Ray could not start or connect "
                                 f"({type(exc).__name__}: {clip(str(exc))})") from None
        started = True
    try:
        remote = ray.remote(num_cpus=TASK_NUM_CPUS, memory=TASK_MEMORY_BYTES,
                            max_retries=3)(run_point)
        pending = [remote.remote(t) for t in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                on_result(ray.get(ref))
    finally:
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------- a whole sweep


class ProgressBar:
    """Points done / total, failures and ETA on stderr, redrawn in place; silent when
    stderr is not a terminal (CI, pipes) unless ``force``."""

    def __init__(self, total: int, skipped: int, enabled: bool | None = None) -> None:
        self.total, self.done, self.failed, self.skipped = total, 0, 0, skipped
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()

    def update(self, rec: dict[str, Any]) -> None:
        self.done += 1
        self.failed += rec.get("status") in ("fault", "error")
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = el / self.done * (self.total - self.done) if self.done else float("nan")
        width = 30
        fill = int(width * (self.done / max(1, self.total)))
        sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
                         f"({self.skipped} already done), {self.failed} failed, "
                         f"ETA {_fmt_s(eta)}   ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "--"
    m, sec = divmod(int(round(s)), 60)
    return f"{m}m{sec:02d}s" if m else f"{sec}s"


@dataclass
class SweepResult:
    """What a sweep did: the records in design order, how many ran and how many were
    already done."""

    records: list[dict[str, Any]]
    ran: int
    skipped: int
    table: Path


def make_tasks(spec: SweepSpec, points: Iterable[Point], out: Path,
               worker_writes: bool = True) -> list[dict[str, Any]]:
    """The picklable task of each point (what :func:`run_point` takes)."""
    return [{"robot": spec.base.robot, "scenario": spec.base.scenario, "overrides": p.overrides,
             "out": str((out / "runs" / p.hash).resolve()), "plots": spec.plots,
             "keep_logs": spec.keep_logs, "index": p.index, "hash": p.hash, "values": p.values,
             "points_dir": str((out / "points").resolve()) if worker_writes else None}
            for p in points]


def run_sweep(spec: SweepSpec, out: Path, engine: str = "local", jobs: int | None = None,
              address: str | None = None, retry_failed: bool = False, fmt: str = "csv",
              progress: bool | None = None, plots: bool = True) -> SweepResult:
    """Run every point of ``spec`` not yet finished in ``out``; write the table and plots.

    Raises:
        SweepSpecError: bad engine or format, or a point the validator refuses.
    """
    check_engine(engine, address, fmt, out)
    points = design_points(spec)
    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.yaml").write_text(yaml.safe_dump(_spec_dict(spec), sort_keys=False))
    ordered, ran, skipped = execute_points(spec, points, out, engine, jobs, address,
                                           retry_failed, progress)
    table = write_table(spec, ordered, out, fmt)
    if plots:
        plot_sweep(spec, ordered, out / "plots")
    return SweepResult(ordered, ran, skipped, table)


def execute_points(spec: SweepSpec, points: Sequence[Point], out: Path, engine: str = "local",
                   jobs: int | None = None, address: str | None = None,
                   retry_failed: bool = False, progress: bool | None = None,
                   pool: Any = None) -> tuple[list[dict[str, Any]], int, int]:
    """Run the points not yet finished in ``out/points``; return (records in the order of
    ``points``, how many ran, how many were already done)."""
    jobs = jobs or os.cpu_count() or 1
    pdir = out / "points"
    have = read_records(pdir)
    todo = [p for p in points if p.hash not in have
            or (retry_failed and have[p.hash].get("status") in ("fault", "error"))]
    bar = ProgressBar(len(todo), len(points) - len(todo), progress)
    records = dict(have)

    def on_result(rec: dict[str, Any]) -> None:
        if rec.get("status") == "interrupted":
            return
        write_record(pdir, rec)  # again from the driver: a Ray worker's disk may be its own
        records[rec["hash"]] = rec
        bar.update(rec)

    tasks = make_tasks(spec, todo, out, worker_writes=engine == "local")
    try:
        if engine == "local":
            run_points_local(tasks, jobs, on_result, pool)
        else:
            run_points_ray(tasks, address, jobs, on_result)
    finally:
        bar.close()
    ordered = [_with_index(records[p.hash], p) for p in points if p.hash in records]
    return ordered, len(todo), len(points) - len(todo)


def _with_index(rec: dict[str, Any], p: Point) -> dict[str, Any]:
    return {**rec, "index": p.index, "values": p.values}


def _spec_dict(spec: SweepSpec) -> dict[str, Any]:
    return {"base": {"robot": spec.base.robot, "scenario": spec.base.scenario,
                     "overrides": spec.base.overrides},
            "axes": {a.key: {"kind": a.kind, "values": a.values, "lo": a.lo, "hi": a.hi,
                             "draws": a.draws} for a in spec.axes},
            "design": spec.design, "samples": spec.samples, "cross": spec.cross,
            "seed": spec.seed, "metrics": spec.metrics}


# --------------------------------------------------------------------------- the table


def metric_columns(metric: str, value: Any, task_axes: Sequence[str]) -> dict[str, Any]:
    """The table cells of one metric: scalars as they are, a per-axis list as one column
    per task axis plus ``.max``, a mapping as one column per entry."""
    if isinstance(value, dict):
        return {f"{metric}.{k}": v for k, v in value.items() if not isinstance(v, dict | list)}
    if isinstance(value, list) and not all(isinstance(v, int | float) for v in value):
        return {metric: "; ".join(str(v) for v in value)}
    if isinstance(value, list):
        names = list(task_axes) if len(value) == len(task_axes) else [str(i) for i in range(len(value))]
        cols: dict[str, Any] = {f"{metric}.{n}": v for n, v in zip(names, value, strict=True)}
        if value and all(isinstance(v, int | float) for v in value):
            cols[f"{metric}.max"] = max(value)
        return cols
    return {metric: value}


def _lookup(summary: dict[str, Any], metric: str) -> Any:
    node: Any = summary
    for part in metric.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def table_rows(spec: SweepSpec, records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per record: index, hash, axis values, status, reason, wall time, metrics."""
    from control.robots import ROBOTS

    axes_cache: dict[str, tuple[str, ...]] = {}
    rows = []
    for rec in records:
        s = rec.get("summary") or {}
        robot = s.get("robot")
        if robot and robot not in axes_cache:
            # a described robot's summary gives its name; its model is the base's file
            src = robot if robot in ROBOTS else (spec.base.robot or "")
            try:
                axes_cache[robot] = tuple(robot_model(src).task_axes)
            except (SweepSpecError, ValueError):
                axes_cache[robot] = ()
        task_axes = axes_cache.get(robot or "", ())
        row: dict[str, Any] = {"index": rec["index"], "hash": rec["hash"]}
        for a in spec.axes:
            v = rec["values"].get(a.key)
            row[a.key] = yaml_value(v) if isinstance(v, list | dict) else v
        row.update(status=rec["status"], exit_status=rec["exit_status"], reason=rec["reason"],
                   wall_time_s=rec["wall_time_s"])
        for m in spec.metrics:
            val = _lookup(s, m)
            if val is None:
                row[m] = None
            else:
                row.update(metric_columns(m, val, task_axes))
        rows.append(row)
    return rows


def write_table(spec: SweepSpec, records: Sequence[dict[str, Any]], out: Path,
                fmt: str = "csv") -> Path:
    """Write results.csv (and results.parquet) atomically; returns the CSV's path."""
    rows = table_rows(spec, records)
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    if not cols:
        cols = ["index", "hash", *[a.key for a in spec.axes], "status", "exit_status", "reason",
                "wall_time_s"]
    dst = out / "results.csv"
    tmp = out / ".results.csv.tmp"
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else (repr(v) if isinstance(v, float) else v))
                        for k, v in r.items()})
    os.replace(tmp, dst)
    if fmt in ("parquet", "both"):
        import pyarrow as pa
        import pyarrow.parquet as pq

        data = {c: [r.get(c) for r in rows] for c in cols}
        pq.write_table(pa.table({c: pa.array([None if v is None else (str(v) if isinstance(
            v, list | dict) else v) for v in vals]) for c, vals in data.items()}),
            out / "results.parquet")
    return dst


def read_table(path: Path) -> list[dict[str, str]]:
    """results.csv as a list of rows (strings), for tests and tools."""
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- plots


def _err_scalar(rec: dict[str, Any], key: str) -> float:
    v = (rec.get("summary") or {}).get(key)
    if not v:
        return float("nan")
    return float(max(v))


def plot_sweep(spec: SweepSpec, records: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """Per numeric axis: steady RMS and max-error distributions, failure and saturation
    rates (PNG, matplotlib Agg). Returns the files written."""
    if not records:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    robot = next(((r.get("summary") or {}).get("robot") for r in records
                  if (r.get("summary") or {}).get("robot")), "kamal")
    k, unit = (1e3, "mm") if robot == "kamal" else (180.0 / math.pi, "deg")
    group_key = spec.group_by
    groups = sorted({str(r["values"].get(group_key)) for r in records}) if group_key else ["all"]
    paths = []
    for ax in spec.axes:
        if ax.key == group_key:
            continue
        vals = [r["values"].get(ax.key) for r in records]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
            continue
        levels: list[float] = sorted({float(v) for v in vals})  # type: ignore[arg-type]
        if len(levels) < 2 or ax.key == "seed":
            continue
        if len(levels) > 8:  # sampled axis: 8 equal-width bins, labelled by their centre
            edges = np.linspace(min(levels), max(levels), 9)
            centre = (edges[:-1] + edges[1:]) / 2
            def binof(v: float, edges: np.ndarray = edges) -> int:
                return min(int(np.searchsorted(edges, v, side="right")) - 1, 7)
            labels = [f"{c:.3g}" for c in centre]
            idx = [binof(float(v)) for v in vals]
        else:
            labels = [f"{v:.3g}" for v in levels]
            idx = [levels.index(float(v)) for v in vals]  # type: ignore[arg-type]
        fig, axs = plt.subplots(3, 1, figsize=(8, 9), sharex=False)
        width = 0.8 / len(groups)
        for gi, g in enumerate(groups):
            sel = [i for i, r in enumerate(records)
                   if group_key is None or str(r["values"].get(group_key)) == g]
            for row, key, title in ((0, "steady_rms_error", "steady-state RMS error"),
                                    (1, "max_error", "max error")):
                data = []
                for b in range(len(labels)):
                    xs = [k * _err_scalar(records[i], key) for i in sel if idx[i] == b]
                    data.append([x for x in xs if math.isfinite(x)] or [float("nan")])
                pos = np.arange(len(labels)) + (gi - (len(groups) - 1) / 2) * width
                bp = axs[row].boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                                      manage_ticks=False)
                color = f"C{gi}"
                for patch in bp["boxes"]:
                    patch.set_facecolor(color)
                    patch.set_edgecolor(color)
                    patch.set_alpha(0.5)
                for part in ("whiskers", "caps", "medians"):
                    for line in bp[part]:
                        line.set_color(color)
                for line in bp["fliers"]:
                    line.set_markeredgecolor(color)
                axs[row].set_ylabel(f"{title} [{unit}] (max over axes)")
                axs[row].set_yscale("log")
            fail, sat = [], []
            for b in range(len(labels)):
                rs = [records[i] for i in sel if idx[i] == b]
                n = max(1, len(rs))
                fail.append(sum(r["status"] in ("fault", "error") for r in rs) / n)
                sat.append(sum(int((r.get("summary") or {}).get("saturations") or 0) > 0
                               for r in rs) / n)
            x = np.arange(len(labels))
            lbl = "" if group_key is None else f"{g}: "
            axs[2].plot(x, fail, "o-", color=f"C{gi}", label=f"{lbl}failure rate")
            axs[2].plot(x, sat, "s--", color=f"C{gi}", label=f"{lbl}saturation rate")
        for a in axs:
            a.set_xticks(np.arange(len(labels)))
            a.set_xticklabels(labels)
            a.set_xlabel(ax.key)
            a.grid(True, alpha=0.3)
        axs[2].set_ylabel("fraction of runs")
        axs[2].set_ylim(-0.05, 1.05)
        axs[2].legend(fontsize=8)
        if group_key:
            handles = [plt.Rectangle((0, 0), 1, 1, color=f"C{i}", alpha=0.5) for i in range(len(groups))]
            axs[0].legend(handles, groups, title=group_key, fontsize=8)
        fig.suptitle(f"sweep over {ax.key} ({len(records)} runs)")
        fig.tight_layout()
        p = out / f"sweep_{ax.key.replace('.', '_')}.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
