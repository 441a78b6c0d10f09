"""``paradapt home`` against the simulated firmware, the lab-template run of the robot
guide (deploy/README.md), a real-time virtual-CAN run and Ctrl-C as a safe stop."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import paradapt.backends
from firmware_bridge.codec import DriveState
from hal.runlog import read_log
from paradapt.cli import main
from paradapt.experiment import run_built
from tests.hal._hw import built
from tests.hal._rt import STALL_REASONS, check_realtime_run

LAB = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab.yaml"


def _lockstep(monkeypatch: pytest.MonkeyPatch, inject: tuple[str, ...] = ()) -> None:
    """``paradapt home`` over the simulated firmware in lockstep (deterministic)."""
    real = paradapt.backends.open_hardware_rig

    def opened(b, scn, opts):  # noqa: ANN001, ANN202
        return real(b, scn, {**opts, "lockstep": True, "inject": list(inject)})

    monkeypatch.setattr(paradapt.backends, "open_hardware_rig", opened)


@pytest.mark.parametrize("lockstep", [True, False], ids=["lockstep", "realtime"])
def test_home_latches_the_configured_lengths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             lockstep: bool) -> None:
    if lockstep:
        _lockstep(monkeypatch)
    out = tmp_path / "home.json"
    status = main(["home", "--backend", "can", "--interface", "virtual", "--config", str(LAB),
                   "--settle", "0.2", "--out", str(out)])
    res = json.loads(out.read_text())
    if not lockstep and status == 3:
        # real time with the lab file's 20 ms watchdog: a stall of the machine may stop
        # the settle, correctly (the lockstep case asserts the procedure)
        assert len(res["faults"]) == 1 and any(r in res["faults"][0] for r in STALL_REASONS)
        assert "drives" not in res
        return
    assert status == 0
    assert res["faults"] == [] and res["motion_m"] <= 1e-3
    assert [d["home_length_m"] for d in res["drives"]] == [4.6177, 3.5563, 3.1762]
    assert [d["node_id"] for d in res["drives"]] == [1, 2, 3]


def test_home_stops_on_a_drive_fault(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _lockstep(monkeypatch, ("drive-fault@0.05",))
    out = tmp_path / "home.json"
    assert main(["home", "--settle", "0.2", "--out", str(out)]) == 3
    res = json.loads(out.read_text())
    assert "drive 1 is no longer ENABLED: state FAULT" in res["faults"][0]
    assert "drives" not in res


@pytest.mark.parametrize(("argv", "words"), [
    (["--backend", "sim"], "--backend 'sim': homing needs drives with encoders; allowed: can"),
    (["--settle", "0"], "--settle 0.0 s outside (0, 60] s"),
    (["--tolerance", "1"], "--tolerance 1.0 m outside (0, 0.1] m")])
def test_home_refuses_bad_arguments(argv: list[str], words: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["home", *argv]) == 2
    assert words in capsys.readouterr().err


def test_robot_guide_lab_template_run(tmp_path: Path) -> None:
    """deploy/README.md 'Running on the robot', against the simulated firmware."""
    out = tmp_path / "run"
    status = main(["run", "--backend", "can", "--interface", "virtual", "--config", str(LAB),
                   "--duration", "1", "--out", str(out), "--no-plots", "--quiet"])
    # real time with the lab file's 20 ms watchdog: only what holds at any speed
    s = check_realtime_run(out, watchdog_s=0.02)  # skips on an explained machine stall
    assert status == 0, s["faults"]
    assert s["backend"] == "can"
    # the lab template's minimum tension holds at encode time
    assert min(s["tension_min_n"]) >= 2.0 - 1e-9 and max(s["tension_max_n"]) <= 80.0


def test_ctrl_c_is_a_graceful_safe_stop(tmp_path: Path) -> None:
    from paradapt.backends import open_hardware_rig

    b = built("can", duration_s=1.0)
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual", "lockstep": True,
                                                   "keep_history": True})

    def progress(k: int, *_: object) -> None:
        if k == 500:  # run_built reports progress every 500 cycles
            raise KeyboardInterrupt

    s = run_built(b, tmp_path, progress=progress, rig=rig, clock=clock)
    assert len(s["faults"]) == 1 and "Ctrl-C" in s["faults"][0]
    assert s["faults"][0].startswith("t=0.500 s")
    assert all(st is DriveState.DISABLED for st in rig.info["firmware"]["states"])
    plant = rig.info["plant"]
    t_zero = next(t for t, u in plant.history if t >= 0.5 - 1e-9 and not any(u))
    assert t_zero <= 0.5 + 2e-3 + 1e-9
    assert np.isfinite(read_log(tmp_path / "log.csv")["u1_n"]).all()

