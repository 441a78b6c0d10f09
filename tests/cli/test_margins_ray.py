"""paradapt margins on the Ray engine gives the local engine's margins (skipped without Ray)."""

from __future__ import annotations

from pathlib import Path

import pytest

from paradapt.margins import SweepRunner, parse_spec, run_margins, write_outputs
from paradapt.sweep import read_table

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.ray

ROOT = Path(__file__).resolve().parents[2]
SPEC = {
    "base": {"robot": "kamal", "set": {"duration_s": 1.0}},
    "lab": str(ROOT / "paradapt" / "scenarios" / "kamal_lab.yaml"),
    "laws": ["theorem1"], "seeds": 2, "multiples": [1, 8],
    "effects": {"camera_jitter": {"scale": ["sensors.camera_latency_jitter_s"],
                                  "with": ["sensors.camera_latency_s"]}},
}


def _margins(out: Path, engine: str) -> tuple[str, list[dict]]:
    spec = parse_spec(SPEC)
    with SweepRunner(spec, out, engine, 2) as runner:
        res = run_margins(spec, out, runner, jobs=2)
    paths = write_outputs(res, out, plot=False)
    return paths["md"].read_text().split("\n", 4)[-1], read_table(paths["levels"])


def test_the_ray_engine_gives_the_local_margins(tmp_path: Path) -> None:
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             log_to_driver=False, configure_logging=False)
    try:
        md_ray, rows_ray = _margins(tmp_path / "ray", "ray")
    finally:
        ray.shutdown()
    md_loc, rows_loc = _margins(tmp_path / "local", "local")
    assert rows_ray == rows_loc
    assert [(r["effect"], r["multiple"], r["verdict"]) for r in rows_loc] == [
        ("baseline", "0", "pass"), ("camera_jitter", "1", "pass"), ("camera_jitter", "8", "fail")]
    assert md_ray == md_loc
    assert "| ×1 (0.005) |" in md_loc
