"""paradapt margins: the search, its early stops, resumption, the spec's refusals, a real run."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

import paradapt.sweep as sweep
from paradapt.cli import main as cli_main
from paradapt.margins import (
    BASELINE,
    LevelSearch,
    MarginSpecError,
    Outcome,
    SweepRunner,
    parse_spec,
    run_margins,
    run_search,
    table_markdown,
    write_outputs,
)

ROOT = Path(__file__).resolve().parents[2]
LAB = str(ROOT / "paradapt" / "scenarios" / "kamal_lab.yaml")
GRID = [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]

SPEC: dict[str, Any] = {
    "base": {"robot": "kamal", "set": {"duration_s": 0.3}},
    "lab": LAB,
    "laws": ["theorem1", "pd"],
    "seeds": 3,
    "multiples": GRID,
    "steady_rms_limit": 1.0e-3,
    "effects": {
        "drive_coulomb": {"scale": ["plant.drive_coulomb"]},
        "torque_lag": {"inverse": ["plant.torque_bandwidth_hz"]},
    },
}


def _spec(**over: Any) -> dict[str, Any]:
    d = copy.deepcopy(SPEC)
    d.update(over)
    return d


# ------------------------------------------------------------------ the search


@pytest.mark.parametrize("mode", ["bisect", "step"])
def test_the_search_finds_the_boundary_of_a_monotone_pass_fail_function(mode: str) -> None:
    """For every threshold, the margin is the largest grid value at or below it; none
    when the lowest fails; the highest, unbounded, when it passes."""
    for thr in [0.005, 0.01, 0.02, 0.3, 0.5, 1.0, 2.9, 3.0, 50.0, 100.0, 1e3]:
        s = run_search(GRID, range(5), lambda m, seed, thr=thr: m <= thr, mode)
        below = [g for g in GRID if g <= thr]
        assert s.margin == (below[-1] if below else None), (mode, thr)
        assert s.bounded_above == (thr < GRID[-1]), (mode, thr)
        tested = [s.multiples[i] for i in s.levels]
        assert len(tested) == len(set(tested))  # no level tested twice


def test_bisection_early_stop_counts_runs_exactly() -> None:
    """Threshold x3 on 9 levels, 10 seeds, x10 failing at seed 4: bisection tests x1 (10
    runs), x10 (fails at its 5th seed: 5 runs), x3 (10 runs) and stops: 25 runs."""
    def passes(m: float, seed: int) -> bool:
        return m <= 3.0 or (m <= 10.0 and seed < 4)

    s = run_search(GRID, range(10), passes, "bisect")
    assert [s.multiples[i] for i in s.levels] == [1.0, 10.0, 3.0]
    assert s.runs == 25
    assert s.levels[6].first_fail == 4 and len(s.levels[6].outcomes) == 5
    assert s.margin == 3.0


def test_stepping_stops_at_the_first_failing_level_and_seed() -> None:
    s = run_search(GRID, range(10), lambda m, seed: m <= 0.1 or (m <= 0.3 and seed < 2), "step")
    assert [s.multiples[i] for i in sorted(s.levels)] == [0.01, 0.03, 0.1, 0.3]  # nothing above
    assert s.runs == 3 * 10 + 3
    assert s.margin == 0.1


def test_a_later_seed_failing_in_parallel_fails_the_level_at_once() -> None:
    s = LevelSearch([1.0, 3.0], range(4), "bisect")
    assert s.wanted(3) == [(1.0, 0), (1.0, 1), (1.0, 2)]
    s.feed(1.0, 2, Outcome(False, [2e-3]))  # seed 2 back first, failing
    assert s.levels[0].verdict is False and s.levels[0].first_fail == 2
    assert s.done and s.margin is None


# ------------------------------------------------------------------ a fake plant behind the sweep engine


def _fake_rms(ov: list[str]) -> float:
    """Steady RMS of a fake run: 0.2 mm, + 0.4 mm per N of drive Coulomb friction, + 0.1 mm
    per ms of torque lag; the pd law 5 mm whatever the effect."""
    d = dict(o.split("=", 1) for o in ov)
    if d.get("controller") == "pd":
        return 5e-3
    rms = 2e-4 + 4e-4 * float(d.get("plant.drive_coulomb", 0.0))
    bw = float(d.get("plant.torque_bandwidth_hz", 0.0))
    if bw > 0:
        rms += 1e-4 * 1e3 / (2 * 3.141592653589793 * bw)
    return rms


class FakeRuns:
    """Stands in for ``paradapt.sweep.run_point`` (one process: ``jobs`` 1)."""

    def __init__(self, stop_after: int | None = None) -> None:
        self.calls = 0
        self.stop_after = stop_after

    def __call__(self, task: dict[str, Any]) -> dict[str, Any]:
        if self.stop_after is not None and self.calls >= self.stop_after:
            raise KeyboardInterrupt
        self.calls += 1
        rms = _fake_rms(task["overrides"])
        return {"index": task["index"], "hash": task["hash"], "values": task["values"],
                "status": "ok", "exit_status": 0, "reason": "", "wall_time_s": 0.0,
                "summary": {"steady_rms_error": [rms, rms / 2], "faults": []}}


def _run(spec: Any, out: Path) -> Any:
    with SweepRunner(spec, out, "local", 1) as runner:
        return run_margins(spec, out, runner, jobs=1)


def test_margins_on_a_fake_plant_and_resumption(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Coulomb: 0.2 + 0.4 F_c mm <= 1 mm up to F_c = 2 N (x1); the lag: up to 8 ms (x3 of
    1.6 ms is 4.8 ms, x10 16 ms fails); pd fails its baseline and runs nothing more. A
    rerun replays every run from points/ and runs none."""
    spec = parse_spec(_spec())
    fake = FakeRuns()
    monkeypatch.setattr(sweep, "run_point", fake)
    res = _run(spec, tmp_path)
    by = {(r.law, r.effect): r for r in res.results}
    assert by[("theorem1", "drive_coulomb")].search.margin == 1.0
    assert by[("theorem1", "torque_lag")].search.margin == 3.0
    assert by[("pd", "drive_coulomb")].status == "baseline fails"
    base = res.baselines[("paradapt", "pd")]
    assert base.verdict is False and len(base.outcomes) == 1  # early stop at seed 0
    runs = sum(r.search.runs for r in res.results if r.search) + sum(
        len(lv.outcomes) for lv in res.baselines.values())
    assert fake.calls == runs == res.ran
    table = table_markdown(res)
    assert "| drive coulomb | `plant.drive_coulomb` (2) | ×1 (2) | fails without it |" in table
    assert "| torque lag | `plant.torque_bandwidth_hz` (100, margin as lab / multiple) | ×3 (33.3)" in table

    paths = write_outputs(res, tmp_path / "report", plot=True)
    assert paths["png"].stat().st_size > 10_000
    data = json.loads(paths["json"].read_text())
    lag = next(m for m in data["margins"] if (m["law"], m["effect"]) == ("theorem1", "torque_lag"))
    assert lag["margin_multiple"] == 3.0 and lag["levels_tested"] == [1.0, 10.0, 3.0]
    assert lag["margin_value"] == pytest.approx(100 / 3)

    again = FakeRuns()
    monkeypatch.setattr(sweep, "run_point", again)
    res2 = _run(parse_spec(_spec()), tmp_path)
    assert again.calls == 0 and res2.ran == 0 and res2.replayed == runs
    assert table_markdown(res2) == table


def test_an_interrupted_search_resumes_with_only_the_missing_runs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = parse_spec(_spec())
    whole = FakeRuns()
    monkeypatch.setattr(sweep, "run_point", whole)
    _run(spec, tmp_path / "whole")
    cut = FakeRuns(stop_after=7)
    monkeypatch.setattr(sweep, "run_point", cut)
    with pytest.raises(KeyboardInterrupt):
        _run(spec, tmp_path / "cut")
    assert len(list((tmp_path / "cut" / "points").glob("*.json"))) == 7
    rest = FakeRuns()
    monkeypatch.setattr(sweep, "run_point", rest)
    res = _run(parse_spec(_spec()), tmp_path / "cut")
    assert rest.calls == whole.calls - 7
    assert res.replayed >= 7


# ------------------------------------------------------------------ the spec's refusals


@pytest.mark.parametrize("over, match", [
    ({"search": "random"}, r"search='random' not allowed; allowed: bisect, step"),
    ({"seeds": 0}, r"seeds=0: allowed an integer in \[1, 1000\]"),
    ({"multiples": [1, 0.3]}, r"multiples must be strictly increasing"),
    ({"multiples": [-1, 3]}, r"multiples must be a list of 1 to 50 positive finite numbers"),
    ({"steady_rms_limit": 0}, r"steady_rms_limit=0: allowed a number > 0"),
    ({"laws": ["theorem9"]}, r"laws: law 'theorem9' on plant engine 'paradapt' refused: .*controller"),
    ({"laws": {"bullet": ["theorem1"]}}, r"plant engine 'bullet' unknown; allowed: paradapt, mujoco"),
    ({"bogus": 1}, r"unknown key\(s\) \['bogus'\]; allowed: \['base', 'lab'"),
    ({"effects": {"x": {"scale": ["plant.no_such_key"]}}},
     r"effects.x: key 'plant.no_such_key' is not in the lab scenario"),
    ({"effects": {"x": {"scale": ["plant.drive_coulomb"], "wobble": 1}}},
     r"effects.x: unknown key\(s\) \['wobble'\]; allowed: \['label', 'scale', 'inverse'"),
    ({"effects": {"x": {"with": ["plant.drive_coulomb"]}}}, r"effects.x: give the keys its magnitude scales"),
    ({"effects": {"j": {"scale": ["sensors.camera_latency_jitter_s"], "multiples": [1, 10]}}},
     r"effects.j at x10 refused: .*camera_latency_jitter_s=0.05 out of range: allowed \[0, 0.04\] s"),
    ({"effects": {BASELINE: {"scale": ["plant.drive_coulomb"]}}}, r"'baseline' is reserved"),
])
def test_bad_specs_are_refused_naming_the_key(over: dict[str, Any], match: str) -> None:
    with pytest.raises(MarginSpecError, match=match):
        parse_spec(_spec(**over), source="spec.yaml")


def test_a_bad_spec_exits_2_naming_the_key(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(json.dumps(_spec(search="random")))
    assert cli_main(["margins", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "search='random' not allowed; allowed: bisect, step" in err
    assert not (tmp_path / "o" / "points").exists()


def test_an_effect_mujoco_does_not_model_is_reported_not_modelled(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("mujoco")
    # MuJoCo models the drive train's friction but not an elastic cable on a massless drum
    effects = {**SPEC["effects"], "cable_compliance": {"inverse": ["plant.cable_ea_n"]}}
    spec = parse_spec(_spec(laws={"paradapt": ["theorem1"], "mujoco": ["theorem1"]},
                            effects=effects))
    assert set(spec.not_modelled["mujoco"]) == {"cable_compliance"}
    assert "plant.cable_ea_n" in spec.not_modelled["mujoco"]["cable_compliance"]
    monkeypatch.setattr(sweep, "run_point", FakeRuns())
    res = _run(spec, tmp_path)
    table = table_markdown(res)
    assert "| drive coulomb | `plant.drive_coulomb` (2) | ×1 (2) | ×1 (2) |" in table
    row = next(line for line in table.splitlines() if line.startswith("| cable compliance"))
    assert row.endswith("| not modelled |"), row
    on_mj = {r.effect: r for r in res.results if r.engine == "mujoco"}
    assert on_mj["cable_compliance"].status == "not modelled"
    assert on_mj["cable_compliance"].search is None
    assert on_mj["drive_coulomb"].search is not None
    both = _spec(laws={"paradapt": ["theorem1", "pd"], "mujoco": ["theorem1"]})
    assert parse_spec(both, plant_engine="mujoco").laws == {"mujoco": ["theorem1"]}
    assert parse_spec(both, laws=["pd"]).laws == {"paradapt": ["pd"], "mujoco": ["pd"]}
    with pytest.raises(MarginSpecError, match=r"--plant-engine 'ode' unknown; allowed: paradapt, mujoco"):
        parse_spec(both, plant_engine="ode")


# ------------------------------------------------------------------ one real run


def test_a_real_tiny_margins_run_gives_the_table(tmp_path: Path) -> None:
    """One law, one effect (the camera's jitter, with the lab's 10 ms latency), two levels,
    one seed, 2 s: x1 (5 ms) tracks; x8 (40 ms) makes a frame older than the supervisor's
    50 ms and faults: the margin is x1, the fault named."""
    spec = {
        "base": {"robot": "kamal", "set": {"duration_s": 2.0}},
        "lab": LAB, "laws": ["theorem1"], "seeds": 1, "multiples": [1, 8],
        "options": {"baseline": False},
        "effects": {"camera_jitter": {"scale": ["sensors.camera_latency_jitter_s"],
                                      "with": ["sensors.camera_latency_s"]}},
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out"
    assert cli_main(["margins", str(path), "--out", str(out), "--jobs", "1", "--quiet",
                     "--no-plot"]) == 0
    md = (out / "margins.md").read_text()
    assert f"`paradapt margins {path} --out {out} --jobs 1`" in md
    assert "| camera jitter | `sensors.camera_latency_jitter_s` (0.005) | ×1 (0.005) |" in md
    assert "| camera jitter | theorem1 | ×8 | 0.04 | fail | 1 |" in md
    assert "stale camera" in md
    data = json.loads((out / "margins.json").read_text())
    (m,) = data["margins"]
    assert m["margin_multiple"] == 1.0 and m["margin_value"] == 0.005 and m["runs"] == 2
    rows = sweep.read_table(out / "levels.csv")
    assert [(r["multiple"], r["verdict"]) for r in rows] == [("1", "pass"), ("8", "fail")]
    assert float(rows[0]["worst_steady_rms.x"]) < 1e-3


@pytest.mark.parametrize("name", ["kamal.yaml", "kamal_k2.yaml"])
def test_the_shipped_specs_are_valid(name: str) -> None:
    """The shipped specs load (every effect built at the ends of its grid); on MuJoCo at
    least the robot-as-built deviation is measured, not reported as not modelled."""
    from paradapt.margins import load_spec

    spec = load_spec(ROOT / "paradapt" / "margin_specs" / name)
    assert spec.seeds == list(range(10)) and spec.limit == 1e-3
    assert "theorem1" in spec.laws["paradapt"]
    if "mujoco" in spec.laws:
        assert "deviation" not in spec.not_modelled.get("mujoco", {})


@pytest.mark.parametrize(("content", "words"), [
    ("fifo", "is a FIFO (named pipe), not a regular file"),
    (b"\x00\x01binary", "is a binary file (NUL byte at offset 0)"),
    (b"base: {robot: kamal}\nbase: {robot: diamond}\n", "duplicate key 'base'"),
    (b"a: &a [*a]\n", "a recursive alias"),
    (b"- just\n- a list\n", "a margins spec is a mapping"),
    (None, "no such file"),
])
def test_a_hostile_margins_spec_is_refused_naming_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], content: object, words: str) -> None:
    """Exit 2 with the spec named and what is wrong, no traceback, no --out left behind
    (a FIFO would hang a plain reader; the spec reader's own refusals are the sweep
    reader's, and were once a traceback here)."""
    import os

    spec = tmp_path / "spec.yaml"
    if content == "fifo":
        os.mkfifo(spec)
    elif isinstance(content, bytes):
        spec.write_bytes(content)
    out = tmp_path / "out"
    assert cli_main(["margins", str(spec), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not out.exists()


def test_margins_out_that_is_a_file_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.write_text("mine\n")
    assert cli_main(["margins", "--out", str(out), "--quiet"]) == 2
    assert "is a file; expected a directory" in capsys.readouterr().err
    assert out.read_text() == "mine\n"
