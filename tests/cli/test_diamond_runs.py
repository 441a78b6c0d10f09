"""ARAS-Diamond through the same runner: the adaptive laws beat the non-adaptive one."""

from __future__ import annotations

from pathlib import Path

import pytest

from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario


@pytest.fixture(scope="module")
def summaries(tmp_path_factory) -> dict[str, dict]:  # noqa: ANN001
    out = tmp_path_factory.mktemp("diamond")
    res = {}
    for law in ("theorem1", "remark1", "nominal"):
        scn = load_scenario(robot="diamond", controller=law, duration_s=6.0)
        res[law] = run_built(build(scn), Path(out) / law)
    return res


@pytest.mark.slow
@pytest.mark.parametrize("law", ["theorem1", "remark1"])
def test_adaptive_laws_are_five_times_better_than_nominal(summaries, law: str) -> None:  # noqa: ANN001
    nom = summaries["nominal"]["steady_rms_error"]
    ada = summaries[law]["steady_rms_error"]
    assert summaries[law]["faults"] == [] and summaries["nominal"]["faults"] == []
    for a, b in zip(ada, nom, strict=True):
        assert b >= 5.0 * a


def test_diamond_summary_uses_torques_within_the_limit(summaries) -> None:  # noqa: ANN001
    s = summaries["theorem1"]
    assert s["robot"] == "diamond" and len(s["tension_max_n"]) == 2
    assert max(s["tension_max_n"]) <= 2.0 and min(s["tension_min_n"]) >= -2.0
    assert len(s["estimates"]) == 39  # cot(alpha) + 36 rigid-body + 2 friction


def test_pose_outside_the_workspace_is_refused_before_running() -> None:
    scn = load_scenario(robot="diamond", overrides=["trajectory.offset=[1.57, 1.55]"])
    with pytest.raises(ValueError, match="workspace"):
        build(scn)


def test_measured_pose_at_a_pole_faults_and_never_sends_nan(tmp_path: Path) -> None:
    import numpy as np

    from hal.base import Status, TrackerSample
    from hal.runlog import read_log
    from paradapt.experiment import open_backend

    b = build(load_scenario(robot="diamond", duration_s=1.0))
    rig = open_backend(b)
    inner = rig.tracker

    class Pole:
        def __getattr__(self, name: str):  # noqa: ANN204
            return getattr(inner, name)

        def read(self, t: float):  # noqa: ANN201
            st, s = inner.read(t)
            if st is Status.OK and t >= 0.2:
                return st, TrackerSample(np.array([1.5, 0.0]), s.t_capture, s.seq)  # γ = 0
            return st, s

    rig.tracker = Pole()  # type: ignore[assignment]
    s = run_built(b, tmp_path, rig=rig)
    assert len(s["faults"]) == 1 and "workspace exit" in s["faults"][0]
    log = read_log(tmp_path / "log.csv")
    assert np.all(np.isfinite(log["u1_nm"])) and np.all(np.isfinite(log["u2_nm"]))
    assert len(log["t_s"]) == 200 + 2  # the cycles before the fault, the 2-period ramp
