"""The Ray engine gives the local engine's table and resumes like it (skipped without Ray).

Ray is an optional extra (``pip install '.[cluster]'``); these tests start a private
local Ray instance (2 CPUs, loopback, no dashboard) once for the module.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from paradapt.sweep import parse_spec, read_table, run_sweep

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.ray

SPEC = {
    "base": {"robot": "kamal", "set": {"duration_s": 0.3}},
    "axes": {"controller": ["theorem1", "nominal"],
             "initial_error.default_kin": {"range": [0.0, 0.2], "num": 2},
             "seed": [0, 1]},
    "metrics": ["steady_rms_error", "max_error", "itae", "saturations", "estimates"],
}


@pytest.fixture(scope="module")
def local_ray():  # noqa: ANN201
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             log_to_driver=False, configure_logging=False)
    yield
    ray.shutdown()


def _without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


def test_ray_engine_gives_the_identical_results_table(tmp_path: Path, local_ray: None) -> None:
    spec = parse_spec(json.loads(json.dumps(SPEC)))
    loc = run_sweep(spec, tmp_path / "local", jobs=2, progress=False, plots=False)
    rem = run_sweep(spec, tmp_path / "ray", engine="ray", jobs=2, progress=False, plots=False)
    assert rem.ran == 8
    a, b = read_table(loc.table), read_table(rem.table)
    assert len(a) == 8 and all(r["status"] == "ok" for r in a)
    assert _without_wall(a) == _without_wall(b)
    # and every run's own summary.json is the same, to the bit, bar its wall time
    for r in a:
        s1 = json.loads((tmp_path / "local" / "runs" / r["hash"] / "summary.json").read_text())
        s2 = json.loads((tmp_path / "ray" / "runs" / r["hash"] / "summary.json").read_text())
        s1.pop("wall_time_s")
        s2.pop("wall_time_s")
        assert s1 == s2


def test_ray_engine_completes_only_the_missing_points(tmp_path: Path, local_ray: None) -> None:
    full = parse_spec(json.loads(json.dumps(SPEC)))
    half = json.loads(json.dumps(SPEC))
    half["axes"]["seed"] = [0]  # the first half of the points, as a killed sweep leaves them
    out = tmp_path / "out"
    first = run_sweep(parse_spec(half), out, jobs=1, progress=False, plots=False)
    assert first.ran == 4
    before = {p.name: p.read_bytes() for p in (out / "points").iterdir()}
    rest = run_sweep(full, out, engine="ray", jobs=2, progress=False, plots=False)
    assert (rest.ran, rest.skipped) == (4, 4)
    for name, data in before.items():
        assert (out / "points" / name).read_bytes() == data
    ref = run_sweep(full, tmp_path / "ref", jobs=2, progress=False, plots=False)
    assert _without_wall(read_table(rest.table)) == _without_wall(read_table(ref.table))


def test_tune_under_ray_finds_the_same_trials_as_locally(tmp_path: Path, local_ray: None) -> None:
    pytest.importorskip("optuna")
    from paradapt.tune import parse_tune_spec, run_tune

    spec = {
        "base": {"robot": "kamal", "set": {"duration_s": 0.3}},
        "search": {"rho": {"range": [0.3, 3.0]}},
        "scenarios": {"axes": {"initial_error.default_kin": [0.0, 0.1]}},
        "trials": 2,
    }
    loc = run_tune(parse_tune_spec(json.loads(json.dumps(spec))), tmp_path / "local", jobs=1)
    rem = run_tune(parse_tune_spec(json.loads(json.dumps(spec))), tmp_path / "ray", engine="ray",
                   jobs=2)
    key = ("trial", "rho", "objective", "fault_fraction")
    assert [[t[k] for k in key] for t in loc.trials] == [[t[k] for k in key] for t in rem.trials]
    assert loc.best_gains == rem.best_gains
