"""The control loop against an earlier version of itself, in the same run: the default 20 s
Kamal-ol-molk lockstep run (as :mod:`benchmarks.sim` times it: ``run_built``, plant,
sensors, estimator, law, supervisor, CSV log) with this tree's :mod:`hal.loop` and
:mod:`hal.supervisor` (B) and with the two files of a git revision (A: :data:`BEFORE_STEPS`,
the last revision whose ``ControlLoop.run`` was one method, unless
``PARADAPT_LOOP_AB_REV`` names another), loaded from ``git show`` as separate modules,
alternating A B B A A B … so that a change of the machine's load during the run affects
both alike.

``loop_ab_ratio_median``: the median over the pairs of B's real-time factor divided by the
A run's beside it (1.0: as fast; 0.95: 5 % slower). Beside it the real-time factor
of every run, the CPU-time ratio (this process's CPU time instead of the wall: waiting
for a CPU on a shared machine is not counted), the thread CPU time per cycle of
``ControlLoop.run`` alone (``loop_ab_loop_cpu_*``: the cycles, the safe stop and the
shutdown, without the set-up and the summary) and the pure-Python reference time.

``python -m benchmarks.loop_ab [PAIRS]`` prints the same report (default 5 pairs).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path
from typing import Any

TOP_LEVEL = False

_ROOT = Path(__file__).resolve().parent.parent


def _module_at(rev: str, name: str) -> types.ModuleType:
    """``hal/<name>.py`` as it is at git revision ``rev``, as a module of its own."""
    src = subprocess.run(["git", "show", f"{rev}:hal/{name}.py"], cwd=_ROOT, check=True,
                         capture_output=True, text=True).stdout
    mod = types.ModuleType(f"hal._ab_{name}")
    mod.__file__ = f"{rev}:hal/{name}.py"
    sys.modules[mod.__name__] = mod  # dataclasses look their module up while building
    exec(compile(src, mod.__file__, "exec"), mod.__dict__)  # noqa: S102 - our own file
    return mod


def _one(variant: str, old: tuple[types.ModuleType, types.ModuleType] | None, scn: Any,
         out: Path) -> tuple[float, float, float]:
    """Wall and CPU seconds of one ``run_built`` of ``scn``, and the thread CPU seconds
    of its ``ControlLoop.run`` alone; ``old`` (loop, supervisor modules): run with those
    instead of this tree's."""
    import paradapt.experiment as ex

    b = ex.build(scn)
    new_loop = ex.ControlLoop
    base: Any = new_loop
    if old is not None:
        loop_mod, sup_mod = old
        b.supervisor = sup_mod.Supervisor(b.supervisor.cfg)
        base = loop_mod.ControlLoop
    spent: list[float] = []

    class Timed(base):  # type: ignore[misc, valid-type]
        def run(self, n_cycles: int) -> Any:
            t0 = time.thread_time()
            try:
                return super().run(n_cycles)
            finally:
                spent.append(time.thread_time() - t0)

    ex.ControlLoop = Timed  # type: ignore[misc]
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        ex.run_built(b, out / variant)
        return time.perf_counter() - t0, time.process_time() - c0, spent[0]
    finally:
        ex.ControlLoop = new_loop  # type: ignore[misc]


#: the last revision with the single-method ``ControlLoop.run``: the baseline the named
#: steps are measured against (needs the git history: a clone, not an sdist)
BEFORE_STEPS = "bb2fc74"


def compare(pairs: int = 5, duration_s: float = 20.0, rev: str | None = None) -> dict[str, Any]:
    """A/B figures of ``pairs`` alternated pairs of ``duration_s`` runs (see the module
    docstring)."""
    from benchmarks._reference import pure_python_reference_s
    from hal import csvformat
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    rev = rev or os.environ.get("PARADAPT_LOOP_AB_REV", BEFORE_STEPS)
    old = (_module_at(rev, "loop"), _module_at(rev, "supervisor"))
    scn = load_scenario(duration_s=duration_s)
    prev_csv = csvformat.use_compiled(False)  # as paradapt run (see benchmarks.sim)
    rtf: dict[str, list[float]] = {"A": [], "B": []}
    cpu: dict[str, list[float]] = {"A": [], "B": []}
    loop_us: dict[str, list[float]] = {"A": [], "B": []}
    n = round(duration_s * scn.rate_hz)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            warm = load_scenario(duration_s=0.5)
            _one("warmA", old, warm, Path(tmp))
            run_built(build(warm), Path(tmp) / "warmB")
            for i in range(pairs):
                for variant in ("AB" if i % 2 == 0 else "BA"):  # a drift cancels too
                    wall, c, lp = _one(f"{variant}{i}", old if variant == "A" else None,
                                       scn, Path(tmp))
                    rtf[variant].append(duration_s / wall)
                    cpu[variant].append(duration_s / c)
                    loop_us[variant].append(1e6 * lp / n)
    finally:
        csvformat.use_compiled(prev_csv)
    ratios = [b / a for a, b in zip(rtf["A"], rtf["B"], strict=True)]
    cpu_ratios = [b / a for a, b in zip(cpu["A"], cpu["B"], strict=True)]
    loop_ratios = [b / a for a, b in zip(loop_us["A"], loop_us["B"], strict=True)]
    return {
        "loop_ab_rev": rev,
        "loop_ab_pairs": pairs,
        "loop_ab_duration_s": duration_s,
        "loop_ab_ratio_median": statistics.median(ratios),
        "loop_ab_ratios": ratios,
        "loop_ab_cpu_ratio_median": statistics.median(cpu_ratios),
        "loop_ab_loop_cpu_us_per_cycle_A_median": statistics.median(loop_us["A"]),
        "loop_ab_loop_cpu_us_per_cycle_B_median": statistics.median(loop_us["B"]),
        "loop_ab_loop_cpu_ratio_median": statistics.median(loop_ratios),
        "loop_ab_realtime_factor_A": rtf["A"],
        "loop_ab_realtime_factor_B": rtf["B"],
        "loop_ab_realtime_factor_A_median": statistics.median(rtf["A"]),
        "loop_ab_realtime_factor_B_median": statistics.median(rtf["B"]),
        "pure_python_reference_s": pure_python_reference_s(),
    }


def run(quick: bool = False) -> dict[str, Any]:
    try:
        return compare(pairs=2 if quick else 5, duration_s=5.0 if quick else 20.0)
    except (OSError, subprocess.CalledProcessError) as exc:  # no git, or no such revision
        return {"error": f"cannot load the revision to compare with: {exc}"}


if __name__ == "__main__":
    print(json.dumps(compare(int(sys.argv[1]) if len(sys.argv) > 1 else 5), indent=2))
