"""The real-time tests' outcome check (tests/hal/_rt.py) can fail: a wrong reason, a
stall stop the run did not measure a stall for before the fault, or one too short to
explain the fault under the limits the run used, fails; only an explained stall skips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import skip_allowed
from tests.hal._rt import check_realtime_run

STALE = "stale encoder feedback: 4 cycles without a sample (limit 3)"


#: the loop's cycle 0 on the monotonic clock in these made-up runs, s
T0 = 1000.0


def _silences(*gaps: tuple[float, float]) -> dict[str, object]:
    """The simulated drives' timed silences: (end in loop time, s; length, ms) each."""
    return {"rx_gaps": [[T0 + end, ms] for end, ms in gaps]}


def _run_dir(tmp_path: Path, faults: list[str], t: list[float], late_us: float = 5.0,
             firmware: dict[str, object] | None = None) -> Path:
    (tmp_path / "summary.json").write_text(json.dumps({"faults": faults}))
    (tmp_path / "run.json").write_text(json.dumps({
        "loop": {"overruns": 0, "t0_monotonic_s": T0}, "firmware": firmware or {},
        "log_sync_flushes": 0}))
    rows = "".join(f"{v},10.0,{late_us},100.0\n" for v in t)
    (tmp_path / "log.csv").write_text("t_s,u1_n,late_us,cycle_us\n" + rows)
    return tmp_path


def test_a_clean_run_passes(tmp_path: Path) -> None:
    s = check_realtime_run(_run_dir(tmp_path, [], [0.0, 0.001, 0.002]))
    assert s["faults"] == []


def test_a_stall_stop_after_a_measured_stall_skips_with_an_allowed_reason(tmp_path: Path) -> None:
    with pytest.raises(pytest.skip.Exception) as exc:
        check_realtime_run(_run_dir(tmp_path, [f"t=0.050 s: {STALE}"], [0.0, 0.001, 0.045]))
    reason = str(exc.value)
    assert reason.startswith("machine stall: 43.0 ms") and skip_allowed(reason)


def test_a_stall_stop_without_a_stall_fails(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="without a measured stall"):
        check_realtime_run(_run_dir(tmp_path, [f"t=0.003 s: {STALE}"], [0.0, 0.001, 0.002]))


def test_a_stall_after_the_fault_does_not_explain_it(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="without a measured stall of 3 ms before it"):
        check_realtime_run(_run_dir(tmp_path, [f"t=0.002 s: {STALE}"], [0.0, 0.001, 0.002, 0.2]))


def test_a_stall_long_before_the_fault_does_not_explain_it(tmp_path: Path) -> None:
    t = [0.0, 0.001, 0.045, *(0.045 + 0.001 * k for k in range(1, 500))]
    with pytest.raises(AssertionError, match="without a measured stall"):
        check_realtime_run(_run_dir(tmp_path, [f"t=0.540 s: {STALE}"], t))


def test_a_starved_simulated_drive_explains_a_stale_encoder(tmp_path: Path) -> None:
    with pytest.raises(pytest.skip.Exception):
        check_realtime_run(_run_dir(tmp_path, [f"t=0.003 s: {STALE}"], [0.0, 0.001, 0.002],
                                    firmware=_silences((0.0035, 4.5))))
    with pytest.raises(AssertionError, match="without a measured stall of 3 ms"):
        # the same silence, begun after the fault, explains nothing
        check_realtime_run(_run_dir(tmp_path, [f"t=0.003 s: {STALE}"], [0.0, 0.001, 0.002],
                                    firmware=_silences((0.0095, 4.5))))


def test_a_stall_shorter_than_the_limit_the_test_raised_fails(tmp_path: Path) -> None:
    fault = "t=0.050 s: stale encoder feedback: 201 cycles without a sample (limit 200)"
    with pytest.raises(AssertionError, match="stall of 200 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.045]))


def test_a_loop_too_slow_to_sleep_is_not_a_stall(tmp_path: Path) -> None:
    d = _run_dir(tmp_path, [f"t=0.004 s: {STALE}"], [0.0, 0.001, 0.002, 0.003], late_us=300.0)
    log = (d / "log.csv").read_text().replace(",100.0\n", ",800.0\n")
    (d / "log.csv").write_text(log)  # 300 µs late + 800 µs of work: never slept
    with pytest.raises(AssertionError, match="without a measured stall"):
        check_realtime_run(d)


def test_a_watchdog_trip_needs_a_silence_as_long_as_the_watchdog(tmp_path: Path) -> None:
    fault = "t=0.100 s: drive 1 is no longer ENABLED: state FAULT (WATCHDOG)"
    with pytest.raises(AssertionError, match="stall of 20 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.002],
                                    firmware=_silences((0.1, 5.0))), watchdog_s=0.02)
    with pytest.raises(pytest.skip.Exception):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.002],
                                    firmware=_silences((0.1, 25.0))), watchdog_s=0.02)


def test_a_drift_stop_needs_a_long_stall(tmp_path: Path) -> None:
    fault = "t=0.300 s: encoders: encoder 1 jumped 30.0 mm in at most 2 ms (limit 5 m/s)"
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.006]))
    with pytest.raises(pytest.skip.Exception):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.2]))


def test_a_wrong_reason_is_refused_even_after_a_stall(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="wrong fault reason"):
        check_realtime_run(_run_dir(tmp_path, ["t=0.2 s: drives: sent 0 of 3 command frames"],
                                    [0.0, 0.001, 0.2]))
    s = check_realtime_run(_run_dir(tmp_path, ["t=0.2 s: drive 1 is no longer ENABLED"],
                                    [0.0, 0.001, 0.002]), expected="no longer ENABLED")
    assert s["faults"] == ["t=0.2 s: drive 1 is no longer ENABLED"]


def test_the_skip_policy_refuses_an_outcome_as_a_reason() -> None:
    assert not skip_allowed("the run ended on its own fault first: ['tracking error']")
    assert not skip_allowed("could not import 'firmware_bridge.busload': boom")  # ours: installed
    assert not skip_allowed("could not import 'numpy': boom")  # installed here
    assert skip_allowed("could not import 'no_such_module_here': No module named ...")


def _truth_log(d: Path, frozen_from: float, frozen_to: float, ref_moves: bool = True) -> Path:
    """A log whose simulated truth stands still over [frozen_from, frozen_to] (the reference
    moving or not), then jumps."""
    rows = []
    for k in range(400):
        t = 0.001 * k
        xt = 0.8 + 0.1 * (frozen_from if frozen_from <= t <= frozen_to else t)
        xd = 0.8 + (0.1 * t if ref_moves else 0.0)
        rows.append(f"{t:.3f},10.0,5.0,100.0,{xt:.9f},0.7,{xd:.9f},0.7\n")
    (d / "log.csv").write_text("t_s,u1_n,late_us,cycle_us,x_true_m,y_true_m,x_d_m,y_d_m\n"
                               + "".join(rows))
    return d


def test_a_starved_simulated_plant_explains_an_encoder_step(tmp_path: Path) -> None:
    """The simulated drives' thread not run for 50 ms: their plant's truth stands still while
    the reference moves, then catches up in one step (an encoder jump): a measured stall.
    The same stand-still with the reference at rest (a platform held still) is none."""
    fault = "t=0.301 s: encoders: encoder 1 jumped 34.0 mm in at most 2 ms (limit 5 m/s)"
    d = _truth_log(_run_dir(tmp_path, [fault], [0.0]), 0.250, 0.300)
    with pytest.raises(pytest.skip.Exception) as exc:
        check_realtime_run(d)
    assert str(exc.value).startswith("machine stall: 49.0 ms")
    _truth_log(d, 0.250, 0.300, ref_moves=False)
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(d)
    _truth_log(d, 0.250, 0.255)
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(d)


def test_drives_starved_past_their_watchdog_explain_a_fall(tmp_path: Path) -> None:
    """The simulated drives' thread not run for 78 ms during the start-up hold (the
    platform at rest, so its truth stands still anyway): their watchdog tripped, they let
    go and the platform fell; the drives' own timed silence is the measured stall. The
    same silence a second earlier, or a short one, explains no fall."""
    fault = "t=0.438 s: encoders: encoder 1 jumped 60.8 mm in at most 3 ms (limit 5 m/s)"
    t = [0.001 * k for k in range(438)]
    with pytest.raises(pytest.skip.Exception) as exc:
        check_realtime_run(_run_dir(tmp_path, [fault], t, firmware={
            **_silences((0.436, 78.2)), "watchdog_trips": 3}))
    assert str(exc.value).startswith("machine stall: 78.2 ms")
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], t, firmware={
            **_silences((0.436, 4.0)), "watchdog_trips": 1}))
    t = [0.001 * k for k in range(1438)]
    late = fault.replace("t=0.438", "t=1.438")
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(_run_dir(tmp_path, [late], t, firmware={
            **_silences((0.436, 78.2)), "watchdog_trips": 3}))


def test_a_starved_firmware_process_explains_a_drift_without_a_watchdog_trip(
        tmp_path: Path) -> None:
    """The simulated serial firmware process not run for 52 ms while the host's loop ran
    on (its log has no gap, and the start-up hold's reference stands still): no watchdog
    trip, but the process then advanced its plant over the whole silence at once under
    the efforts it held, and the platform drifted 356 mm. Its timed silence ending at
    the fault is the measured stall."""
    fault = "t=0.347 s: encoders: encoder 1 jumped -355.6 mm in at most 52 ms (limit 5 m/s)"
    t = [0.001 * k for k in range(347)]
    with pytest.raises(pytest.skip.Exception) as exc:
        check_realtime_run(_run_dir(tmp_path, [fault], t, firmware={
            **_silences((0.346, 51.8), (0.1, 3.0)), "watchdog_trips": 0}))
    assert str(exc.value).startswith("machine stall: 51.8 ms")
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], t, firmware={"watchdog_trips": 0}))


def test_the_drives_silence_does_not_explain_a_stale_camera(tmp_path: Path) -> None:
    """The simulated camera is not the drives: their timed silence backs an encoder or
    drive fault, never a stale camera, which needs a stall of the loop itself."""
    fault = "t=0.100 s: stale camera: 30.0 ms since the last frame (limit 25 ms)"
    t = [0.001 * k for k in range(100)]
    with pytest.raises(AssertionError, match="without a measured stall of 25 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], t, firmware=_silences((0.1, 40.0))))
