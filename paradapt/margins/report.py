"""The outputs: the table, every level tested, levels.csv, margins.json and the plot."""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paradapt.margins.runs import MarginsResult, SearchResult
from paradapt.margins.search import Level
from paradapt.margins.spec import BASELINE, Effect, MarginSpec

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
