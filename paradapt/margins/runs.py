"""The runs: a trial as a sweep point, the sweep engine as the runner, the driver of every
search."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from paradapt.margins.search import Level, LevelSearch, Outcome, Trial
from paradapt.margins.spec import BASELINE, Effect, MarginSpec, MarginSpecError
from paradapt.scenario import ScenarioError, load_scenario
from paradapt.sweep import (
    Point,
    SweepSpec,
    execute_points,
    scenario_hash,
)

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
