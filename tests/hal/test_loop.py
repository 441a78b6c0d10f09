"""The control loop on the sim rig: closed-loop accuracy, determinism, faults, the log."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hal.base import Status, TrackerSample
from hal.runlog import RunLog, read_log
from paradapt.experiment import SUMMARY_KEYS, build, open_backend, run_built
from paradapt.scenario import load_scenario


@pytest.fixture(scope="module")
def default_12s(tmp_path_factory) -> tuple[dict, Path]:  # noqa: ANN001
    out = tmp_path_factory.mktemp("run")
    b = build(load_scenario(duration_s=12.0))
    return run_built(b, out), out


@pytest.mark.slow
def test_theorem1_meets_the_accuracy_bounds(default_12s) -> None:  # noqa: ANN001
    s, _ = default_12s
    assert s["faults"] == []
    assert max(s["steady_rms_error"]) <= 1.5e-3
    assert max(s["steady_max_error"]) <= 5e-3
    assert abs(s["estimates"]["c"] / s["true_parameters"]["c"] - 1) <= 0.02
    assert abs(s["estimates"]["d"] / s["true_parameters"]["d"] - 1) <= 0.02
    assert min(s["tension_min_n"]) >= 2.0 - 1e-9
    assert max(s["tension_max_n"]) <= 80.0
    assert s["saturations"] == 0


def test_summary_has_exactly_the_documented_keys(default_12s) -> None:  # noqa: ANN001
    s, out = default_12s
    on_disk = json.loads((out / "summary.json").read_text())
    assert tuple(on_disk) == SUMMARY_KEYS
    assert set(on_disk["sensor_model"]) == {"camera_rate_hz", "camera_noise_m",
                                            "encoder_counts_per_rev"}
    assert on_disk["sensor_model"]["encoder_counts_per_rev"] == 120_000
    assert len(on_disk["rms_error"]) == 2


def test_log_has_one_row_per_cycle_with_documented_columns(default_12s) -> None:  # noqa: ANN001
    _, out = default_12s
    log = read_log(out / "log.csv")
    assert len(log["t_s"]) == 12_000
    for col in ("x_m", "y_d_m", "e_x_m", "nu_y_m_per_s", "u3_n", "est_c", "est_m", "q1_m",
                "l7_m", "x_true_m"):
        assert col in log
    np.testing.assert_allclose(np.diff(log["t_s"]), 1e-3, atol=1e-9)


def test_same_seed_gives_an_identical_log(tmp_path: Path) -> None:
    scn = load_scenario(duration_s=1.0)
    run_built(build(scn), tmp_path / "a")
    run_built(build(scn), tmp_path / "b")
    assert (tmp_path / "a" / "log.csv").read_bytes() == (tmp_path / "b" / "log.csv").read_bytes()
    other = load_scenario(duration_s=1.0, seed=7)
    run_built(build(other), tmp_path / "c")
    assert (tmp_path / "a" / "log.csv").read_bytes() != (tmp_path / "c" / "log.csv").read_bytes()


def test_nominal_law_is_ten_times_worse(tmp_path: Path) -> None:
    s_t1 = run_built(build(load_scenario(duration_s=12.0)), tmp_path / "t1")
    s_nom = run_built(build(load_scenario(duration_s=12.0, controller="nominal")), tmp_path / "n")
    assert s_nom["faults"] == []
    ratio = max(a / b for a, b in zip(s_nom["steady_rms_error"], s_t1["steady_rms_error"],
                                      strict=True))
    assert ratio >= 10.0


class _NanTracker:
    """Wraps the sim tracker and corrupts its output from time ``t_bad`` on."""

    def __init__(self, inner, t_bad: float, value: float = math.nan) -> None:  # noqa: ANN001
        self.inner = inner
        self.t_bad = t_bad
        self.value = value

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(self.inner, name)

    def read(self, t: float):  # noqa: ANN201
        st, s = self.inner.read(t)
        if st is Status.OK and t >= self.t_bad:
            return st, TrackerSample(np.full(2, self.value), s.t_capture, s.seq)
        return st, s


def _run_with(tmp_path: Path, mutate) -> tuple[dict, dict]:  # noqa: ANN001
    b = build(load_scenario(duration_s=2.0))
    rig = open_backend(b)
    mutate(rig)
    s = run_built(b, tmp_path, rig=rig)
    return s, read_log(tmp_path / "log.csv")


def test_nan_measurement_stops_safely_with_readable_log(tmp_path: Path) -> None:
    def mutate(rig) -> None:  # noqa: ANN001
        rig.tracker = _NanTracker(rig.tracker, 0.5)

    s, log = _run_with(tmp_path, mutate)
    assert len(s["faults"]) == 1 and "non-finite camera measurement" in s["faults"][0]
    assert s["faults"][0].startswith("t=0.500 s")
    assert len(log["t_s"]) == 500 + 2  # every cycle before the fault, the 2-period ramp
    assert np.all(log["u1_n"] <= 80.0) and np.all(log["u1_n"] >= 0.0)


def test_stale_camera_stops_safely(tmp_path: Path) -> None:
    class Frozen:
        def __init__(self, inner) -> None:  # noqa: ANN001
            self.inner = inner

        def __getattr__(self, name: str):  # noqa: ANN204
            return getattr(self.inner, name)

        def read(self, t: float):  # noqa: ANN201
            st, s = self.inner.read(min(t, 0.3))
            return (Status.STALE, s) if t > 0.3 else (st, s)

    def mutate(rig) -> None:  # noqa: ANN001
        rig.tracker = Frozen(rig.tracker)

    s, _ = _run_with(tmp_path, mutate)
    assert "stale camera" in s["faults"][0]
    assert s["faults"][0].startswith("t=0.351 s")  # 50 ms after the last frame at 0.30 s


def test_runlog_survives_a_cut_last_line(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    log = RunLog(path, ["t_s", "x_m"], flush_rows=1)
    log.write((0.0, 1.0))
    log.write((0.001, 1.5))
    log.close()
    with open(path, "a") as fh:
        fh.write("0.002,1.")  # a kill in the middle of a row
    data = read_log(path)
    np.testing.assert_array_equal(data["x_m"], [1.0, 1.5])


def test_runlog_is_readable_before_close(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    log = RunLog(path, ["t_s"], flush_rows=10)
    for k in range(25):
        log.write((k,))
    assert len(read_log(path)["t_s"]) == 20  # two buffers are on disk already
    log.close()
    assert len(read_log(path)["t_s"]) == 25


def test_runlog_writes_flag_columns_as_integers(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    with RunLog(path, ["t_s", "saturated"], int_columns=["saturated"]) as log:
        log.write((0.001, 1))
    assert path.read_text().splitlines()[1] == "0.001,1"
    with pytest.raises(ValueError, match="not columns"):
        RunLog(tmp_path / "x.csv", ["t_s"], int_columns=["nope"])


def test_second_ctrl_c_during_the_safe_stop_is_held_off(tmp_path: Path) -> None:
    """Ctrl-C, then Ctrl-C again while the ramp runs: the stop, shutdown and log complete."""
    import os
    import signal

    b = build(load_scenario(duration_s=2.0))
    rig = open_backend(b)
    inner_tracker = rig.tracker
    adv = rig.lockstep.advance  # type: ignore[union-attr]
    state = {"stopping": False}

    class Interrupting:
        def __getattr__(self, name: str):  # noqa: ANN204
            return getattr(inner_tracker, name)

        def read(self, t: float):  # noqa: ANN201
            if t >= 0.3 and not state["stopping"]:
                state["stopping"] = True
                raise KeyboardInterrupt
            return inner_tracker.read(t)

    def advance(dt: float) -> None:
        if state["stopping"]:
            os.kill(os.getpid(), signal.SIGINT)  # the second Ctrl-C, inside the ramp
        adv(dt)

    rig.tracker = Interrupting()  # type: ignore[assignment]
    rig.lockstep.advance = advance  # type: ignore[union-attr]
    # the handler the run must give back: Python's default from a terminal, SIG_IGN when
    # the suite was started in the background of a non-interactive shell
    before = signal.getsignal(signal.SIGINT)
    s = run_built(b, tmp_path, rig=rig)
    assert any("Ctrl-C" in f for f in s["faults"])
    assert (tmp_path / "summary.json").exists() and (tmp_path / "run.json").exists()
    assert len(read_log(tmp_path / "log.csv")["t_s"]) == 300 + 2  # + the ramp's 2 rows
    assert not rig.info["world"].enabled  # drives disabled
    assert signal.getsignal(signal.SIGINT) is before


def test_sigterm_takes_the_same_safe_stop_as_ctrl_c(tmp_path: Path) -> None:
    """``kill`` (SIGTERM) during a run: safe stop, drives disabled, log and summary
    written, the reason and the signal recorded; the handlers are given back."""
    import os
    import signal

    from hal.loop import terminate_gracefully

    b = build(load_scenario(duration_s=1.0))
    rig = open_backend(b)
    adv = rig.lockstep.advance  # type: ignore[union-attr]
    sent: list[bool] = []

    def advance(dt: float) -> None:
        if rig.info["world"].t >= 0.3 and not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)
        adv(dt)

    rig.lockstep.advance = advance  # type: ignore[union-attr]
    before = signal.getsignal(signal.SIGTERM)
    with terminate_gracefully():
        s = run_built(b, tmp_path, rig=rig)
    assert len(s["faults"]) == 1 and "terminated (SIGTERM): safe stop" in s["faults"][0]
    assert not rig.info["world"].enabled
    log = read_log(tmp_path / "log.csv")
    assert 300 <= len(log["t_s"]) <= 305 and np.all(log["u1_n"] <= 80.0)
    assert signal.getsignal(signal.SIGTERM) is before
