"""Gain tuning against a robust objective (``paradapt tune``), and gains files.

A tune spec::

    base: {robot: kamal, set: {duration_s: 10}}   # as in a sweep spec
    controller: theorem1
    start: default            # preset for the gains not searched; also the first trial
    search:                   # gain: {range: [lo, hi], log: true|false}
      rho: {range: [0.3, 3.0], log: true}
      gamma_k: {range: [0.05, 1.0], log: true}      # one value for every entry
    scenarios:                # the perturbed scenarios every trial is evaluated on
      axes: {initial_error.default_kin: [0.0, 0.1, 0.2], seed: [0, 1]}
      design: cartesian       # (with samples / cross / seed as in a sweep spec)
    objective:
      metric: steady_rms_error  # a per-axis summary list; a run's value is its max
      quantile: 0.9             # the robust statistic over the scenarios
      fault_value: 1.0          # a run that faulted or failed counts as this value
      saturation_penalty: 0.0   # + this × the fraction of runs with a saturated cycle
    trials: 30
    seed: 0                   # Optuna's TPE sampler
    compare: [default, paper] # presets evaluated by the same objective in the report

The search is Optuna's TPE sampler in this process, one trial after another; a trial's
scenarios run in parallel through the sweep engine — local processes, or Ray tasks with
``--engine ray`` (Optuna with Ray-parallel evaluation, not Ray Tune: the parallelism that
matters is the scenario set, and a sequential TPE stays reproducible for a seed). The
``start`` preset is enqueued as the first trial, so the best gains found are never worse
on the objective than the preset the search starts from. Every run goes through
``paradapt run``'s code path and is cached under ``out/points`` like a sweep's, so an
interrupted tune rerun reuses the runs already done.

Outputs: ``best_gains.yaml`` (a gains file: ``paradapt run --gains best_gains.yaml``),
``trials.csv``, ``best_so_far.png``, ``report.md`` (best, start and ``compare`` presets
under the same objective), and ``chosen_sweep/`` (the sweep table and plots of the chosen
gains over the scenario set).

Gains file format (what :func:`load_gains_file` accepts)::

    robot: kamal              # checked against the scenario's robot
    controller: theorem1
    gains: {K1: [10.0, 10.0], K2: [50.0, 50.0], delta: 100.0, rho: 1.0, Gamma: [1.0], gamma_k: [0.2, 0.2]}
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from paradapt.gainsfile import (  # noqa: F401  (the tune command's API)
    FILE_PRESET,
    GAIN_RANGES,
    GainsFileError,
    check_gains,
    gains_file_overrides,
    load_gains_file,
    looks_like_gains_file,
    write_gains_file,
)
from paradapt.scenario import GAIN_KEYS, load_scenario
from paradapt.sweep import (
    MAX_POINTS,
    Base,
    SweepSpec,
    SweepSpecError,
    design_points,
    execute_points,
    local_pool,
    parse_base,
    parse_spec,
    read_spec_file,
    run_sweep,
    yaml_value,
)

TUNE_KEYS = ("base", "controller", "start", "search", "scenarios", "objective", "trials", "seed",
             "compare")
OBJECTIVE_KEYS = ("metric", "quantile", "fault_value", "saturation_penalty")
TUNE_PRESET = "tune"


# --------------------------------------------------------------------------- tune spec


@dataclass
class Objective:
    """The robust objective: quantile of a per-run scalar, faults and saturation penalised."""

    metric: str = "steady_rms_error"
    quantile: float = 0.9
    fault_value: float = 1.0
    saturation_penalty: float = 0.0

    def run_value(self, rec: dict[str, Any]) -> float:
        """A run's scalar: the max over task axes of the metric; ``fault_value`` if the
        run faulted or failed."""
        if rec.get("status") != "ok":
            return self.fault_value
        v = (rec.get("summary") or {}).get(self.metric)
        if isinstance(v, list):
            v = max(v) if v else None
        if not isinstance(v, int | float) or not math.isfinite(v):
            return self.fault_value
        return float(v)

    def evaluate(self, records: list[dict[str, Any]]) -> dict[str, float]:
        """The objective and its parts over one trial's records."""
        vals = np.array([self.run_value(r) for r in records], dtype=float)
        sat = float(np.mean([int((r.get("summary") or {}).get("saturations") or 0) > 0
                             for r in records])) if records else 0.0
        fail = float(np.mean([r.get("status") != "ok" for r in records])) if records else 1.0
        q = float(np.quantile(vals, self.quantile)) if len(vals) else self.fault_value
        return {"objective": q + self.saturation_penalty * sat, "quantile_value": q,
                "median_value": float(np.median(vals)) if len(vals) else math.nan,
                "fault_fraction": fail, "saturation_fraction": sat, "runs": float(len(records))}


@dataclass
class SearchRange:
    """One searched gain: [lo, hi], log-uniform when ``log``; applies to every entry."""

    name: str
    lo: float
    hi: float
    log: bool = True


@dataclass
class TuneSpec:
    """A validated tune spec (module docstring)."""

    base: Base
    controller: str
    start: str
    search: list[SearchRange]
    scenarios: SweepSpec
    objective: Objective
    trials: int = 30
    seed: int = 0
    compare: list[str] = field(default_factory=list)
    robot: str = "kamal"
    start_gains: dict[str, Any] = field(default_factory=dict)
    presets: dict[str, dict[str, Any]] = field(default_factory=dict)


def load_tune_spec(path: str | Path, max_points: int = MAX_POINTS) -> TuneSpec:
    src = Path(path)
    return parse_tune_spec(read_spec_file(src, "tune spec"), str(src), src.parent, max_points)


def parse_tune_spec(data: Any, source: str = "<tune spec>", base_dir: Path | None = None,
                    max_points: int = MAX_POINTS) -> TuneSpec:
    """Validate a tune spec mapping (every key named in its error). ``max_points``: the
    most scenarios one trial may run (the scenario set's design size, as in a sweep).

    Raises:
        SweepSpecError: the first problem found.
    """
    from control.laws import LAWS

    if not isinstance(data, dict):
        raise SweepSpecError(f"{source}: a tune spec is a mapping with keys {list(TUNE_KEYS)}")
    unknown = sorted(set(data) - set(TUNE_KEYS))
    if unknown:
        raise SweepSpecError(f"{source}: unknown key(s) {unknown}; allowed: {list(TUNE_KEYS)}")
    base = parse_base(data.get("base"), source, base_dir)
    ctrl = data.get("controller", "theorem1")
    if not isinstance(ctrl, str) or ctrl not in LAWS:
        raise SweepSpecError(f"controller={ctrl!r} not allowed; allowed: {', '.join(LAWS)}")
    scn = load_scenario(robot=base.robot, path=base.scenario, overrides=base.overrides)
    presets = {name: p[ctrl] for name, p in scn.gain_presets.items() if ctrl in p}
    start = data.get("start", scn.gains)
    if not isinstance(start, str) or start not in presets:
        raise SweepSpecError(f"start={start!r}: no preset with {ctrl} gains; presets: {list(presets)}")
    compare = data.get("compare") or []
    if not isinstance(compare, list):
        raise SweepSpecError(f"compare={compare!r}: a list of preset names; presets: "
                             f"{list(presets)}")
    for c in compare:
        if not isinstance(c, str) or c not in presets:
            raise SweepSpecError(f"compare names {c!r}: no preset with {ctrl} gains; presets: "
                                 f"{list(presets)}")
    raw = data.get("search") or {}
    if not isinstance(raw, dict) or not raw:
        raise SweepSpecError("search must name at least one gain: NAME: {range: [lo, hi], log: true}")
    search = []
    for name, r in raw.items():
        if not isinstance(name, str) or name not in GAIN_KEYS:
            raise SweepSpecError(f"search: {name!r} is not a gain; gains: {list(GAIN_KEYS)}")
        if not isinstance(r, dict) or set(r) - {"range", "log"} or "range" not in r:
            raise SweepSpecError(f"search.{name}: expected {{range: [lo, hi], log: true|false}}")
        b = r["range"]
        if (not isinstance(b, list) or len(b) != 2 or not all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in b) or not b[0] < b[1]):
            raise SweepSpecError(f"search.{name}: range must be [lo, hi] with lo < hi; got {b!r}")
        lo, hi, meaning = GAIN_RANGES[name]
        if not (lo <= b[0] and b[1] <= hi):
            raise SweepSpecError(f"search.{name}: range {b} outside the allowed [{lo:g}, {hi:g}] "
                                 f"({meaning})")
        log = bool(r.get("log", True))
        if log and b[0] <= 0:
            raise SweepSpecError(f"search.{name}: a log range needs lo > 0; got {b}")
        search.append(SearchRange(name, float(b[0]), float(b[1]), log))
    sc = data.get("scenarios")
    if not isinstance(sc, dict):
        raise SweepSpecError("scenarios: a mapping with axes (and design, samples, cross, seed) "
                             "as in a sweep spec")
    bad = sorted(set(sc) - {"axes", "design", "samples", "cross", "seed"})
    if bad:
        raise SweepSpecError(f"scenarios: unknown key(s) {bad}; allowed: axes, design, samples, "
                             "cross, seed")
    sweep = parse_spec({**sc, "base": data.get("base"), "metrics": [
        "steady_rms_error", "max_error", "steady_max_error", "saturations", "faults"]},
        f"{source}: scenarios", base_dir, max_points=max_points)
    sweep.base = base
    o = data.get("objective") or {}
    if not isinstance(o, dict) or set(o) - set(OBJECTIVE_KEYS):
        raise SweepSpecError(f"objective: allowed keys {list(OBJECTIVE_KEYS)}; got {o!r}")
    for key, want in (("metric", str), ("quantile", float), ("fault_value", float),
                      ("saturation_penalty", float)):
        v = o.get(key)
        ok = isinstance(v, str) if want is str else (
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v))
        if key in o and not ok:
            raise SweepSpecError(f"objective.{key}={v!r}: expected "
                                 + ("a metric name" if want is str else "a finite number"))
    obj = Objective(**o)
    if obj.fault_value < 0 or obj.saturation_penalty < 0:
        raise SweepSpecError(f"objective: fault_value={obj.fault_value} and saturation_penalty="
                             f"{obj.saturation_penalty} must be >= 0")
    if obj.metric not in ("steady_rms_error", "rms_error", "max_error", "steady_max_error", "itae"):
        raise SweepSpecError(f"objective.metric={obj.metric!r}: allowed steady_rms_error, rms_error, "
                             "max_error, steady_max_error, itae")
    if not 0.0 <= obj.quantile <= 1.0:
        raise SweepSpecError(f"objective.quantile={obj.quantile}: allowed [0, 1]")
    trials = data.get("trials", 30)
    if not isinstance(trials, int) or isinstance(trials, bool) or not 1 <= trials <= 100_000:
        raise SweepSpecError(f"trials={trials!r}: allowed an integer in [1, 100000]")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SweepSpecError(f"seed={seed!r}: allowed an integer >= 0")
    return TuneSpec(base, ctrl, start, search, sweep, obj, trials, seed, compare, scn.robot,
                    dict(presets[start]), {k: dict(v) for k, v in presets.items()})


# --------------------------------------------------------------------------- running


def _trial_spec(spec: TuneSpec, gains: dict[str, Any]) -> SweepSpec:
    """The scenario set with ``gains`` as the preset ``tune`` of the controller."""
    sw = spec.scenarios
    ov = [*spec.base.overrides, f"controller={spec.controller}",
          f"gain_presets.{TUNE_PRESET}={yaml_value({spec.controller: gains})}",
          f"gains={TUNE_PRESET}"]
    return SweepSpec(Base(spec.base.robot, spec.base.scenario, ov), sw.axes, sw.design,
                     sw.samples, sw.cross, sw.seed, sw.metrics, False, False, None, sw.source)


def gains_with(spec: TuneSpec, params: dict[str, float]) -> dict[str, Any]:
    """The start preset with the searched gains replaced (one value for every entry)."""
    g = {k: (list(v) if isinstance(v, list) else v) for k, v in spec.start_gains.items()}
    for k, v in params.items():
        g[k] = [float(v)] if isinstance(g[k], list) else float(v)
    return g


def evaluate_gains(spec: TuneSpec, gains: dict[str, Any], out: Path, engine: str, jobs: int | None,
                   address: str | None, pool: Any = None
                   ) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """Run the scenario set with ``gains`` (cached in ``out/points``); the objective."""
    sw = _trial_spec(spec, gains)
    recs, _, _ = execute_points(sw, design_points(sw), out, engine, jobs, address, progress=False,
                                pool=pool)
    return spec.objective.evaluate(recs), recs


@dataclass
class TuneResult:
    best_gains: dict[str, Any]
    best: dict[str, float]
    start: dict[str, float]
    compare: dict[str, dict[str, float]]
    trials: list[dict[str, Any]]
    out: Path


def run_tune(spec: TuneSpec, out: Path, engine: str = "local", jobs: int | None = None,
             address: str | None = None, trials: int | None = None,
             progress: bool = False) -> TuneResult:
    """Search the gains, write the gains file and the report (module docstring)."""
    try:
        import optuna
    except ImportError:
        raise SweepSpecError("paradapt tune needs Optuna: pip install 'paradapt[tune]'") from None
    import contextlib
    import os
    import sys
    import time

    out.mkdir(parents=True, exist_ok=True)
    cache = out / "evals"
    ray_started = False
    jobs = jobs or os.cpu_count() or 1
    stack = contextlib.ExitStack()
    # one pool of workers for every trial (their imports are paid once)
    pool = stack.enter_context(local_pool(jobs)) if engine == "local" and jobs > 1 else None
    if engine == "ray":
        try:
            import ray
        except ImportError:
            raise SweepSpecError("--engine ray needs Ray: pip install 'paradapt[cluster]'") from None
        if not ray.is_initialized():  # one Ray session for every trial
            if address is None:
                ray.init(num_cpus=max(1, jobs or 2), include_dashboard=False,
                         _node_ip_address="127.0.0.1", log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False)
            ray_started = True
    try:
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = optuna.samplers.TPESampler(seed=spec.seed)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        start_params = {}
        for r in spec.search:
            v = spec.start_gains[r.name]
            v0 = float(v[0] if isinstance(v, list) else v)
            if r.lo <= v0 <= r.hi:
                start_params[r.name] = v0
        study.enqueue_trial(start_params)
        rows: list[dict[str, Any]] = []
        t0 = time.perf_counter()
        n_trials = trials or spec.trials

        def objective(trial: Any) -> float:
            params = {r.name: trial.suggest_float(r.name, r.lo, r.hi, log=r.log) for r in spec.search}
            res, _ = evaluate_gains(spec, gains_with(spec, params), cache, engine, jobs, address, pool)
            best = min([row["objective"] for row in rows] + [res["objective"]])
            rows.append({"trial": trial.number, **params, **res, "best_so_far": best,
                         "elapsed_s": time.perf_counter() - t0})
            if progress and sys.stderr.isatty():
                sys.stderr.write(f"\rtune: trial {trial.number + 1}/{n_trials}, objective "
                                 f"{res['objective']:.4g}, best {best:.4g}   ")
                sys.stderr.flush()
            return float(res["objective"])

        study.optimize(objective, n_trials=n_trials)
        if progress and sys.stderr.isatty():
            sys.stderr.write("\n")
        best_params = dict(study.best_trial.params)
        best_gains = gains_with(spec, best_params)
        best_res = next(r for r in rows if r["trial"] == study.best_trial.number)
        start_res, _ = evaluate_gains(spec, dict(spec.start_gains), cache, engine, jobs, address, pool)
        comp = {}
        for name in spec.compare:
            comp[name], _ = evaluate_gains(spec, dict(spec.presets[name]), cache, engine, jobs, address,
                                        pool)
        # the chosen gains' sweep over the scenario set: table and plots
        chosen = _trial_spec(spec, best_gains)
        chosen.metrics = ["steady_rms_error", "max_error", "steady_max_error", "saturations",
                          "estimates", "faults"]
        run_sweep(chosen, out / "chosen_sweep", engine=engine, jobs=jobs, address=address,
                  progress=False, plots=True)
    finally:
        stack.close()
        if ray_started:
            import ray

            ray.shutdown()
    write_gains_file(out / "best_gains.yaml", spec.robot, spec.controller, best_gains,
                     note=f"paradapt tune: best of {len(rows)} trials, objective "
                          f"{spec.objective.quantile:g}-quantile of {spec.objective.metric}",
                     objective=best_res["objective"])
    _write_trials(out / "trials.csv", rows)
    _plot_best_so_far(out / "best_so_far.png", rows, start_res, comp)
    result = TuneResult(best_gains, {k: best_res[k] for k in start_res}, start_res, comp, rows, out)
    (out / "report.md").write_text(report_text(spec, result))
    return result


def _write_trials(path: Path, rows: list[dict[str, Any]]) -> None:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in r.items()})


def _plot_best_so_far(path: Path, rows: list[dict[str, Any]], start: dict[str, float],
                      comp: dict[str, dict[str, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    n = [r["trial"] + 1 for r in rows]
    ax.semilogy(n, [r["objective"] for r in rows], "o", ms=4, alpha=0.5, label="trial")
    ax.semilogy(n, [r["best_so_far"] for r in rows], "-", lw=2, label="best so far")
    ax.axhline(start["objective"], color="k", ls="--", label="start preset")
    for i, (name, res) in enumerate(comp.items()):
        ax.axhline(res["objective"], color=f"C{i + 2}", ls=":", label=f"preset {name}")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (robust quantile)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def report_text(spec: TuneSpec, res: TuneResult) -> str:
    """The markdown report: the objective of the best, start and compared gains."""
    o = spec.objective
    lines = [f"# paradapt tune: {spec.robot} / {spec.controller}", "",
             f"Objective: {o.quantile:g}-quantile over {int(res.start['runs'])} scenarios of "
             f"max-over-axes {o.metric} (a faulted run counts {o.fault_value:g}), "
             f"+ {o.saturation_penalty:g} × fraction of runs with saturation.",
             f"Search: {', '.join(f'{r.name} in [{r.lo:g}, {r.hi:g}]' for r in spec.search)}; "
             f"{len(res.trials)} trials (TPE, seed {spec.seed}; trial 0 = preset {spec.start}).", "",
             "| gains | objective | median | fault fraction | saturation fraction |",
             "|---|---|---|---|---|"]
    def row(name: str, r: dict[str, float]) -> str:
        return (f"| {name} | {r['objective']:.6g} | {r['median_value']:.6g} | "
                f"{r['fault_fraction']:.3g} | {r['saturation_fraction']:.3g} |")
    lines.append(row("best (best_gains.yaml)", res.best))
    lines.append(row(f"start preset {spec.start}", res.start))
    for name, r in res.compare.items():
        lines.append(row(f"preset {name}", r))
    lines += ["", "Best gains: `" + yaml_value(res.best_gains) + "`", ""]
    return "\n".join(lines) + "\n"
