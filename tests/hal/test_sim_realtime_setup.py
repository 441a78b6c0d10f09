"""How the simulated firmware is set up for real-time runs: one CPU shared with the
loop (and given back afterwards), a watchdog that a stall of the whole VM does not
trip unless one was asked for, and the loop/bus sections of the summary."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from hal.backends import (
    SIM_REALTIME_WATCHDOG_S,
    pin_calling_thread,
    restore_affinity,
    sim_firmware_cpu,
)
from hal.config import parse_config
from paradapt.backends import open_hardware_rig
from tests.hal._hw import built, run_hw
from tests.hal._rt import check_realtime_run
from tests.hal._syswrites import system_settings, watching_env, writes_under

LAB = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab.yaml"

needs_affinity = pytest.mark.skipif(not hasattr(os, "sched_getaffinity"),
                                    reason="no CPU affinity on this platform")


@needs_affinity
def test_sim_firmware_cpu_is_the_configured_one_or_the_last_allowed() -> None:
    assert sim_firmware_cpu(parse_config({})) == max(os.sched_getaffinity(0))
    assert sim_firmware_cpu(parse_config({"hardware": {"loop": {"cpu": 0}}})) == 0


@needs_affinity
def test_pinning_is_given_back() -> None:
    before = os.sched_getaffinity(0)
    cpu = max(before)
    saved = pin_calling_thread(cpu)
    try:
        assert os.sched_getaffinity(0) == {cpu}
    finally:
        restore_affinity(saved)
    assert os.sched_getaffinity(0) == before
    assert pin_calling_thread(None) is None


def _watchdog(opts: dict) -> float:
    b = built("can", 0.2)
    rig, _ = open_hardware_rig(b, b.scenario, {"interface": "virtual", **opts})
    return rig.info["config"].watchdog_timeout_s


def test_simulated_drives_in_real_time_get_a_stall_tolerant_watchdog() -> None:
    assert _watchdog({}) == SIM_REALTIME_WATCHDOG_S == 0.25
    assert _watchdog({"watchdog_s": 0.02}) == 0.02  # asked for: kept
    assert _watchdog({"config": str(LAB)}) == 0.02  # the lab file's value: kept
    assert _watchdog({"lockstep": True}) == 0.02  # lockstep: no stalls, the real default


@needs_affinity
def test_real_time_run_over_virtual_can_shares_one_cpu_and_gives_it_back(tmp_path: Path) -> None:
    before = os.sched_getaffinity(0)
    _, log, rig, clock = run_hw(tmp_path, "can", {"interface": "virtual"}, duration_s=0.3)
    st = clock.stats()
    assert st["cpus"] == [rig.info["loop_cpu"]] == [max(before)]
    assert os.sched_getaffinity(0) == before  # the rig and the clock gave the CPUs back
    check_realtime_run(tmp_path)  # skips on an explained machine stall
    assert st["cycles"] + st["missed_periods"] == 300  # every period ran or was counted


def test_lockstep_summary_has_loop_and_bus_without_lateness(tmp_path: Path) -> None:
    s, *_ = run_hw(tmp_path, "can", {"interface": "virtual", "lockstep": True}, duration_s=0.3)
    assert s["loop"]["cycles"] == 300 and s["loop"]["overruns"] == 0
    assert s["loop"]["late_p99_s"] is None  # nothing waits in lockstep
    assert s["bus"]["frames_sent"] >= 900 and s["bus"]["errors"] == 0


def test_workqueue_routing_writes_the_mask_and_gives_it_back(tmp_path: Path) -> None:
    from hal.rt import restore_unbound_workqueues, route_unbound_workqueues

    mask = tmp_path / "cpumask"
    mask.write_text("3\n")
    before, note = route_unbound_workqueues(1, str(mask))
    assert before == "3" and mask.read_text() == "2" and note.startswith("routed to CPU 1")
    assert route_unbound_workqueues(1, str(mask))[0] is None  # already there: nothing to undo
    restore_unbound_workqueues(before, str(mask))
    assert mask.read_text() == "3"
    gone, note = route_unbound_workqueues(0, str(tmp_path / "missing" / "cpumask"))
    assert gone is None and note.startswith("not routed")


def test_the_write_watch_sees_a_write(tmp_path: Path) -> None:
    """The detector of the next test can fail: it catches open() and os.open for writing."""
    with writes_under(str(tmp_path)) as hits:
        (tmp_path / "a").write_text("x")
        os.close(os.open(tmp_path / "b", os.O_WRONLY | os.O_CREAT))
        (tmp_path / "a").read_text()  # reading is not a write
    assert hits == [str(tmp_path / "a"), str(tmp_path / "b")]


def test_the_child_process_write_watch_sees_a_write(tmp_path: Path) -> None:
    """The watch tests/hal/test_signals.py puts on the host process and its firmware child
    can fail: a child (and its own child) writing under a watched tree is recorded."""
    import subprocess
    import sys

    watched = tmp_path / "watched"
    watched.mkdir()
    env, log = watching_env(str(tmp_path), prefixes=(str(watched) + "/",))
    code = ("import os, subprocess, sys; open(sys.argv[1] + '/a', 'w').close(); "
            "subprocess.run([sys.executable, '-c', "
            "'import os, sys; os.close(os.open(sys.argv[1] + \"/b\", os.O_WRONLY | os.O_CREAT))', "
            "sys.argv[1]], check=True); open(sys.argv[1] + '/a').read()")
    subprocess.run([sys.executable, "-c", code, str(watched)], env=env, check=True)
    lines = Path(log).read_text().splitlines()
    assert [line.split()[1] for line in lines] == [str(watched / "a"), str(watched / "b")]


@needs_affinity
def test_serial_sim_leaves_the_machine_as_it_found_it(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """``--backend serial --port sim`` writes nothing under /sys or /proc/sys (issue 14:
    the kernel's work-queue cpumask stays as it was), neither this process nor the
    firmware process it spawns, and gives the CPU affinity back."""
    env, child_log = watching_env(str(tmp_path))
    for key in ("PYTHONPATH", "PARADAPT_SYSWRITES_LOG", "PARADAPT_SYSWRITES_PREFIXES"):
        monkeypatch.setenv(key, env[key])  # inherited by the firmware process
    before, settings = os.sched_getaffinity(0), system_settings()
    with writes_under("/sys", "/proc/sys") as hits:
        s, _, rig, clock = run_hw(tmp_path / "run", "serial", {"port": "sim"}, duration_s=0.3)
    assert hits == []
    assert not Path(child_log).exists() or Path(child_log).read_text() == ""
    assert rig.info["firmware"]["stats"]["frames_in"] > 0  # the watched child did serve
    assert system_settings() == settings
    assert clock.stats()["cpus"] == [rig.info["loop_cpu"]]
    assert os.sched_getaffinity(0) == before
    assert rig.info["config"].watchdog_timeout_s == SIM_REALTIME_WATCHDOG_S
    assert "kernel_workqueues" not in json.loads((tmp_path / "run" / "run.json").read_text())


def test_workqueue_routing_is_an_opt_in_of_the_configuration(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``hardware.loop.route_workqueues: true`` routes for the run and gives the mask
    back (on a stand-in mask file here); the default leaves it alone."""
    import hal.backends.serial as serial_backend
    from hal.rt import route_unbound_workqueues

    assert parse_config({}).route_workqueues is False
    assert parse_config({"hardware": {"loop": {"route_workqueues": True}}}).route_workqueues
    with pytest.raises(ValueError, match="route_workqueues"):
        parse_config({"hardware": {"loop": {"route_workqueues": "yes"}}})
    mask = tmp_path / "cpumask"
    mask.write_text("3\n")
    seen: list[str] = []

    def route(cpu: int | None) -> tuple[str | None, str]:
        got = route_unbound_workqueues(cpu, str(mask))
        seen.append(mask.read_text())
        return got

    monkeypatch.setattr(serial_backend, "route_unbound_workqueues", route)
    monkeypatch.setattr(serial_backend, "restore_unbound_workqueues",
                        lambda before: before and mask.write_text(before))
    cfg = tmp_path / "hw.yaml"
    cfg.write_text("hardware:\n  backend: serial\n  loop:\n    route_workqueues: true\n"
                   "robot:\n  model: kamal\n  drives:\n    - {node_id: 1}\n    - {node_id: 2}\n"
                   "    - {node_id: 3}\n")
    _, _, rig, _ = run_hw(tmp_path / "run", "serial",
                          {"port": "sim", "config": str(cfg), "watchdog_s": 1.0},
                          duration_s=0.1)
    cpu = rig.info["loop_cpu"]
    assert seen == [format(1 << cpu, "x")] and mask.read_text() == "3"
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["kernel_workqueues"].startswith(f"routed to CPU {cpu} for the run (was mask 3)")


def test_ticks_are_stamped_when_actually_sent() -> None:
    """A host stalled inside a cycle sends its tick late; the drives latch on receipt,
    so the encoder sample is stamped with the send time (else a stall reads as an
    encoder jump: 40 mm "in 1 ms" after a 30 ms stall)."""
    from hal.backends.common import DriveBus

    class Link:
        def send_batch(self, frames: list) -> int:
            return len(frames)

    bus = DriveBus(lambda: Link(), parse_config({}), "can")  # type: ignore[arg-type, return-value]
    bus.link = Link()  # type: ignore[assignment]
    seq = bus._seq + 1  # noqa: SLF001
    bus.send_tick(1.000, [10.0] * 3, True)
    assert bus.t_of(seq) == 1.000  # lockstep: the nominal time
    bus.time_source = lambda: None  # real time, clock not started yet
    bus.send_tick(1.001, [10.0] * 3, True)
    assert bus.t_of(seq + 1) == 1.001
    bus.time_source = lambda: 1.032  # real time, 30 ms late
    bus.send_tick(1.002, [10.0] * 3, True)
    assert bus.t_of(seq + 2) == 1.032
