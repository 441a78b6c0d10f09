"""paradapt sweep: spec validation, designs, resumption, failures recorded, the CLI."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from paradapt.cli import main as cli_main
from paradapt.sweep import (
    SweepSpecError,
    design_points,
    parse_spec,
    read_records,
    read_table,
    run_sweep,
    yaml_value,
)

TINY = {
    "base": {"robot": "kamal", "set": {"duration_s": 0.3}},
    "axes": {"controller": ["theorem1", "nominal"], "seed": {"range": [0, 1], "step": 1}},
    "metrics": ["steady_rms_error", "max_error", "saturations", "estimates.c"],
}


def _spec(**over: object) -> dict:
    d = json.loads(json.dumps(TINY))
    d.update(over)
    return d


# ------------------------------------------------------------------ validation


def test_bad_axis_key_is_refused_naming_it() -> None:
    with pytest.raises(SweepSpecError, match=r"sensors\.camera_nois"):
        parse_spec(_spec(axes={"sensors.camera_nois": [0.0, 1e-4]}))


def test_axis_range_outside_the_scenario_range_is_refused_naming_axis_and_range() -> None:
    with pytest.raises(SweepSpecError) as exc:
        parse_spec(_spec(axes={"sensors.camera_noise_m": {"range": [0.0, 5.0], "num": 3}}))
    msg = str(exc.value)
    assert "axis 'sensors.camera_noise_m'" in msg and "allowed [0, 0.1]" in msg


def test_axis_naming_an_unknown_robot_parameter_is_refused() -> None:
    with pytest.raises(SweepSpecError, match="initial_error.*unknown parameter"):
        parse_spec(_spec(axes={"initial_error.q": [0.1]}))


@pytest.mark.parametrize("axis, match", [
    ({"range": [1.0, 0.0], "num": 2}, "lo > hi"),
    ({"range": [0.0, 1.0], "num": 0}, r"num=0 must be an integer in \[1"),
    ({"range": [0.0, 1.0], "num": 2, "step": 0.5}, "num or step, not both"),
    ({"loguniform": [0.0, 1.0], "draws": 2}, "0 < lo"),
    ({"uniform": [0.0, 1.0]}, "draws=None"),
    ({"between": [0, 1]}, "exactly one of range"),
    ([], "empty list"),
])
def test_malformed_axis_is_refused(axis: object, match: str) -> None:
    with pytest.raises(SweepSpecError, match=match):
        parse_spec(_spec(axes={"projection": axis}))


def test_unknown_metric_design_and_spec_keys_are_refused() -> None:
    with pytest.raises(SweepSpecError, match="metric 'steady_rms'"):
        parse_spec(_spec(metrics=["steady_rms"]))
    with pytest.raises(SweepSpecError, match="metric 'estimates.q'.*no parameter"):
        parse_spec(_spec(metrics=["estimates.q"]))
    with pytest.raises(SweepSpecError, match="design='grid'"):
        parse_spec(_spec(design="grid"))
    with pytest.raises(SweepSpecError, match="needs samples"):
        parse_spec(_spec(design="lhs"))
    with pytest.raises(SweepSpecError, match=r"unknown key\(s\) \['axis'\]"):
        parse_spec({**_spec(), "axis": {}})


def test_a_combination_the_validator_refuses_names_the_point() -> None:
    spec = parse_spec(_spec(axes={"effort.u_min": [2.0, 70.0], "effort.u_max": [60.0, 80.0]}))
    with pytest.raises(SweepSpecError, match=r"point 2 .*u_min=70.0 must be below effort.u_max=60"):
        design_points(spec)


# ------------------------------------------------------------------ designs


def test_cartesian_design_is_the_product_in_a_fixed_order_with_distinct_hashes() -> None:
    pts = design_points(parse_spec(_spec()))
    assert [p.values for p in pts] == [
        {"controller": "theorem1", "seed": 0}, {"controller": "theorem1", "seed": 1},
        {"controller": "nominal", "seed": 0}, {"controller": "nominal", "seed": 1}]
    assert len({p.hash for p in pts}) == 4
    assert [p.hash for p in pts] == [p.hash for p in design_points(parse_spec(_spec()))]


def test_lhs_design_puts_one_sample_in_each_stratum_and_crosses_the_named_axes() -> None:
    spec = parse_spec(_spec(design="lhs", samples=10, seed=3, cross=["controller"],
                            axes={"controller": ["theorem1", "nominal"],
                                  "sensors.camera_noise_m": {"range": [0.0, 5e-4]},
                                  "projection": {"uniform": [0.1, 0.2], "draws": 1}}))
    pts = design_points(spec)
    assert len(pts) == 20
    noise = sorted({p.values["sensors.camera_noise_m"] for p in pts})
    assert len(noise) == 10
    strata = sorted(int(v / 5e-4 * 10) for v in noise)
    assert strata == list(range(10))
    for a, b in zip(pts[::2], pts[1::2], strict=True):  # each sample once per controller
        assert a.values["controller"] == "theorem1" and b.values["controller"] == "nominal"
        assert a.values["sensors.camera_noise_m"] == b.values["sensors.camera_noise_m"]
    again = design_points(spec)
    assert [p.hash for p in again] == [p.hash for p in pts]
    other = design_points(parse_spec({**spec_dict_for_seed(spec, 4)}))
    assert [p.hash for p in other] != [p.hash for p in pts]


def spec_dict_for_seed(spec: object, seed: int) -> dict:
    return _spec(design="lhs", samples=10, seed=seed, cross=["controller"],
                 axes={"controller": ["theorem1", "nominal"],
                       "sensors.camera_noise_m": {"range": [0.0, 5e-4]},
                       "projection": {"uniform": [0.1, 0.2], "draws": 1}})


def test_random_draws_are_seeded_and_within_bounds() -> None:
    spec = parse_spec(_spec(axes={"sensors.camera_noise_m": {"loguniform": [1e-5, 1e-3], "draws": 5}}))
    vals = [p.values["sensors.camera_noise_m"] for p in design_points(spec)]
    assert len(set(vals)) == 5 and all(1e-5 <= v <= 1e-3 for v in vals)


@pytest.mark.parametrize("v", [1e-05, 0.1, 3, [0.2, 0.2], True, "theorem1", {"K1": [1.0]}])
def test_yaml_value_round_trips_through_the_set_parser(v: object) -> None:
    from paradapt.scenario import _parse_override

    assert _parse_override(f"k={yaml_value(v)}")[1] == v


# ------------------------------------------------------------------ running


def test_sweep_runs_ordinary_runs_and_resumes_without_rerunning(tmp_path: Path) -> None:
    spec = parse_spec(_spec())
    res = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False)
    assert (res.ran, res.skipped) == (4, 0)
    rows = read_table(res.table)
    assert [r["controller"] for r in rows] == ["theorem1", "theorem1", "nominal", "nominal"]
    for r, rec in zip(rows, res.records, strict=True):
        # the row is the run's own summary.json (the same code path as paradapt run)
        s = json.loads((tmp_path / "runs" / r["hash"] / "summary.json").read_text())
        assert float(r["steady_rms_error.x"]) == s["steady_rms_error"][0]
        assert float(r["estimates.c"]) == s["estimates"]["c"]
        assert r["status"] == "ok" and rec["summary"]["seed"] == int(r["seed"])
        assert not (tmp_path / "runs" / r["hash"] / "log.csv").exists()  # keep_logs: false
    # the adaptive law beats the non-adaptive one in the table
    assert float(rows[0]["max_error.max"]) < float(rows[2]["max_error.max"])
    before = {p.name: p.read_bytes() for p in (tmp_path / "points").iterdir()}
    again = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False)
    assert (again.ran, again.skipped) == (0, 4)
    assert read_table(again.table) == rows
    victim = rows[1]["hash"]
    (tmp_path / "points" / f"{victim}.json").unlink()
    third = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False)
    assert (third.ran, third.skipped) == (1, 3)
    after = {p.name: p.read_bytes() for p in (tmp_path / "points").iterdir()}
    assert {k: v for k, v in after.items() if victim not in k} == {
        k: v for k, v in before.items() if victim not in k}
    rows3 = read_table(third.table)
    assert [r["hash"] for r in rows3] == [r["hash"] for r in rows]
    assert [r["steady_rms_error.x"] for r in rows3] == [r["steady_rms_error.x"] for r in rows]


def test_failed_points_are_recorded_with_their_reason_and_the_sweep_goes_on(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import paradapt.experiment as experiment

    real = experiment.run_built

    def flaky(b, out, **kw):  # noqa: ANN001, ANN003, ANN202
        if b.scenario.seed == 1:
            raise RuntimeError("simulated crash of the plant")
        return real(b, out, **kw)

    monkeypatch.setattr(experiment, "run_built", flaky)
    # 0.2 mm: below the start-up's sub-millimetre peak, a supervised safe stop
    spec = parse_spec(_spec(axes={"safety.max_error": [0.0002, 0.25], "seed": [0, 1]}))
    res = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=True)
    rows = read_table(res.table)
    by = {(r["safety.max_error"], r["seed"]): r for r in rows}
    assert by[("0.0002", "0")]["status"] == "fault"
    assert by[("0.0002", "0")]["exit_status"] == "3"
    assert "error" in by[("0.0002", "0")]["reason"]
    assert by[("0.25", "0")]["status"] == "ok" and by[("0.25", "0")]["reason"] == ""
    for k in (("0.0002", "1"), ("0.25", "1")):
        assert by[k]["status"] == "error"
        assert by[k]["reason"] == "RuntimeError: simulated crash of the plant"
    assert (tmp_path / "plots" / "sweep_safety_max_error.png").stat().st_size > 10_000
    # failures count as finished; --retry-failed reruns exactly them
    monkeypatch.setattr(experiment, "run_built", real)
    assert run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False).ran == 0
    retry = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False, retry_failed=True)
    assert retry.ran == 3
    st = {(r["safety.max_error"], r["seed"]): r["status"] for r in read_table(retry.table)}
    assert st == {("0.0002", "0"): "fault", ("0.0002", "1"): "fault", ("0.25", "0"): "ok",
                  ("0.25", "1"): "ok"}


def test_parallel_local_workers_give_the_same_table_as_one_process(tmp_path: Path) -> None:
    spec = parse_spec(_spec())
    a = run_sweep(spec, tmp_path / "a", jobs=1, progress=False, plots=False)
    b = run_sweep(spec, tmp_path / "b", jobs=2, progress=False, plots=False)
    drop = lambda rows: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]  # noqa: E731
    assert drop(read_table(a.table)) == drop(read_table(b.table))


def _wait_for_points(proc: subprocess.Popen, out: Path, n: int) -> None:
    """Until the running sweep ``proc`` has recorded ``n`` points (120 s at the most)."""
    deadline = time.monotonic() + 120
    while len(read_records(out / "points")) < n:
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        assert time.monotonic() < deadline, f"the sweep finished fewer than {n} points in 120 s"
        time.sleep(0.02)  # polling for a condition, not synchronising on a delay


def test_a_killed_sweep_rerun_completes_only_the_missing_points(tmp_path: Path) -> None:
    spec_file = tmp_path / "spec.yaml"
    import yaml

    spec_file.write_text(yaml.safe_dump(_spec(axes={"seed": {"range": [0, 5], "step": 1}},
                                              base={"robot": "kamal", "set": {"duration_s": 1.0}})))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "paradapt.cli", "sweep", str(spec_file), "--out", str(out),
           "--jobs", "1", "--quiet", "--no-plots"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        _wait_for_points(proc, out, 2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = read_records(out / "points")
    assert 2 <= len(done) < 6
    first = {h: (out / "points" / f"{h}.json").read_bytes() for h in done}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"({6 - len(done)} run now, {len(done)} already done)" in res.stdout
    for h, data in first.items():
        assert (out / "points" / f"{h}.json").read_bytes() == data
    rows = read_table(out / "results.csv")
    assert [int(r["seed"]) for r in rows] == list(range(6))
    assert all(r["status"] == "ok" for r in rows)


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.add(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_the_workers_die_with_a_killed_sweep(tmp_path: Path) -> None:
    """``kill -9`` of the sweep alone (not its process group): its pool workers end with it
    instead of running their points on into the directory a rerun will use."""
    import yaml

    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(yaml.safe_dump(_spec(axes={"seed": {"range": [0, 7], "step": 1}},
                                              base={"robot": "kamal", "set": {"duration_s": 2.0}})))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "paradapt.cli", "sweep", str(spec_file),
                             "--out", str(out), "--jobs", "2", "--quiet", "--no-plots"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        _wait_for_points(proc, out, 1)
        workers = _children(proc.pid)
        assert workers, "the sweep runs no worker processes"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.02)  # polling for the workers' end, with a deadline
        left = sorted(w for w in workers if _alive(w))
        assert not left, f"workers {left} still run after the sweep was killed"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_spec_files_are_read_as_strictly_as_scenario_files(tmp_path: Path) -> None:
    """A key given twice is refused with both lines (PyYAML would keep the last one and
    sweep an axis the user did not mean); ``5e-4`` is a number, as in a scenario file."""
    from paradapt.sweep import load_spec

    spec = tmp_path / "twice.yaml"
    spec.write_text("base: {robot: kamal}\naxes:\n  seed: [0, 1]\n  seed: [2, 3]\n")
    with pytest.raises(SweepSpecError, match=r"duplicate key 'seed' \(first given on line 3, "
                       r"again on line 4\)"):
        load_spec(spec)
    spec.write_text("base: {robot: kamal}\naxes: {sensors.camera_noise_m: [0.0, 5e-4]}\n")
    assert load_spec(spec).axes[0].values == [0.0, 5e-4]
    spec.write_bytes(b"base: {robot: kamal}\n\x00")
    with pytest.raises(SweepSpecError, match="is a binary file"):
        load_spec(spec)


def test_the_shipped_example_specs_are_accepted_point_by_point() -> None:
    """examples/: every point of the sweep, and the tune's scenario set, passes the
    scenario validator (the projection boxes are centred on the nominal values, so a 20 %
    start needs the wider box the sweep spec sets)."""
    from paradapt.sweep import load_spec
    from paradapt.tune import load_tune_spec

    root = Path(__file__).resolve().parents[2] / "examples" / "kamal_robustness"
    spec = load_spec(root / "sweep.yaml")
    points = design_points(spec)
    assert len(points) == 600 and len({p.hash for p in points}) == 600
    assert load_tune_spec(root / "tune.yaml").trials == 16


def test_cli_refuses_a_bad_spec_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text("base: {robot: kamal}\naxes: {sensors.camera_noise_m: [0.0, 7.0]}\n")
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "axis 'sensors.camera_noise_m': value 7.0 refused" in err and "allowed [0, 0.1]" in err
    assert not (tmp_path / "o").exists()


def test_parquet_table_needs_pyarrow_or_matches_the_csv(tmp_path: Path) -> None:
    spec = parse_spec(_spec(axes={"seed": [0]}))
    try:
        import pyarrow.parquet as pq
    except ImportError:
        with pytest.raises(SweepSpecError, match=r"--format parquet needs pyarrow: pip install"):
            run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False, fmt="parquet")
        assert not (tmp_path / "points").exists()
        return
    res = run_sweep(spec, tmp_path, jobs=1, progress=False, plots=False, fmt="both")
    table = pq.read_table(tmp_path / "results.parquet").to_pylist()
    rows = read_table(res.table)
    assert [r["hash"] for r in table] == [r["hash"] for r in rows]
    assert table[0]["steady_rms_error.x"] == float(rows[0]["steady_rms_error.x"])


def test_the_non_adaptive_law_takes_theorem1s_scalar_step_with_equal_results(tmp_path: Path) -> None:
    import paradapt.experiment as ex
    from paradapt.scenario import load_scenario

    scn = load_scenario(controller="nominal", duration_s=1.0)
    b = ex.build(scn)
    assert type(b.law).__name__ == "Theorem1Fast" and not b.law.adaptive
    fast = ex.run_built(b, tmp_path / "fast")
    generic_law = ex.make_law("nominal", b.robot, b.law.gains, b.law.effort, b.law.theta_k0,
                              b.law.theta_m0, b.law.box_k, b.law.box_m)
    assert type(generic_law).__name__ == "Nominal"
    b.law = generic_law
    slow = ex.run_built(b, tmp_path / "slow")
    for k in ("rms_error", "steady_rms_error", "max_error", "itae", "tension_min_n", "tension_max_n"):
        assert fast[k] == pytest.approx(slow[k], rel=1e-9, abs=1e-12), k
    assert fast["estimates"] == fast["initial_estimates"] == slow["estimates"]
