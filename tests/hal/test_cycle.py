"""The cycle's named steps and the supervisor's verdicts: each check's verdict (which check,
the stop it needs, its message), the order in which the checks speak when several faults
hold at once, and the loop's run kept to a short method over the steps."""

from __future__ import annotations

import inspect
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from control.estimation import TaskEstimator
from hal.base import EncoderSample, Status, TrackerSample
from hal.cycle import Cycle
from hal.loop import ControlLoop, LockstepClock, log_columns
from hal.runlog import RunLog, read_log
from hal.supervisor import SafetyConfig, Stop, Supervisor, Verdict, is_emergency
from paradapt.experiment import build, open_backend
from paradapt.scenario import load_scenario


def _cfg(**kw: object) -> SafetyConfig:
    base: dict = dict(limit_lo=(1.0,) * 3, limit_hi=(50.0,) * 3, rating=(80.0,) * 3,
                      hold=(5.0,) * 3, workspace_lo=(0.0, 0.0), workspace_hi=(2.0, 2.0),
                      max_error=(0.05, 0.1), axis_units=("m", "rad"), max_condition=1.5,
                      infeasible_cycles=2, slack_n=(0.5,) * 3, home_pose=(1.0, 1.0),
                      start_tolerance=0.01)
    base.update(kw)
    return SafetyConfig(**base)


# each check: (call on a fresh supervisor, the verdict's check, the exact message)
_CHECKS = [
    (lambda s: s.encoders_verdict(True, None), "encoders", "no encoder sample"),
    (lambda s: s.encoders_verdict(True, (1.0, math.nan, 2.0)), "encoders",
     "non-finite encoder value [1, nan, 2]"),
    (lambda s: [s.encoders_verdict(False, (1.0, 2.0, 3.0)) for _ in range(4)][-1], "encoders",
     "stale encoder feedback: 4 cycles without a sample (limit 3)"),
    (lambda s: s.camera_verdict(0.0, 0.0, (math.nan, 1.0)), "camera",
     "non-finite camera measurement [nan, 1]"),
    (lambda s: s.camera_verdict(1.0, 0.5, None), "camera",
     "stale camera: last frame 500.0 ms old (limit 50 ms)"),
    (lambda s: s.camera_verdict(0.0, 0.0, (1.5, 1.0)), "start pose",
     "start check: the first camera frame [1.5, 1] is 0.5 m from the homing pose [1, 1] on "
     "axis 1, above the tolerance 0.01 m (safety.start_tolerance_m); check the camera "
     "calibration and the homing before running"),
    (lambda s: s.state_verdict((math.nan, 1.0), (0.0, 0.0)), "state",
     "non-finite position estimate [nan, 1.0]"),
    (lambda s: s.state_verdict((3.0, 1.0), (0.0, 0.0)), "state",
     "workspace exit: axis 1 at 3 outside [0, 2]"),
    (lambda s: s.state_verdict((1.0, 1.0), (0.0, -0.2)), "state",
     "tracking error -0.2 rad on axis 2 above the limit 0.1 rad (safety.max_error_rad)"),
    (lambda s: s.command_verdict(SimpleNamespace(condition=1.50003)), "command",
     "ill-conditioned estimated Jacobian: cond(J^T) = 1.50003 above the limit 1.5 (check the "
     "kinematic estimates and their projection box)"),
    (lambda s: s.clip([math.nan, 100.0, 0.0])[1], "limits",
     "non-finite command nan on actuator 1"),
    (lambda s: [s.feasibility_verdict(False) for _ in range(3)][-1], "feasibility",
     "sustained infeasibility: no tensions in limits realise the commanded wrench for 3 "
     "cycles (limit 2)"),
    (lambda s: s.drives_verdict([0, 0x12, 0]), "drives", "drive 2 fault bits 0x0012"),
    (lambda s: s.slack_verdict([1.0, 0.2, 3.0]), "slack",
     "slack cable 2: tension 0.2 N below the slack threshold 0.5 N (the model takes the "
     "cables as taut)"),
]


@pytest.mark.parametrize(("call", "check", "text"), _CHECKS,
                         ids=[f"{c}-{i}" for i, (_, c, _t) in enumerate(_CHECKS)])
def test_each_check_gives_a_verdict_with_its_check_stop_and_message(call, check: str,  # noqa: ANN001
                                                                    text: str) -> None:
    verdict = call(Supervisor(_cfg()))
    assert isinstance(verdict, Verdict)
    assert (verdict.check, verdict.stop, verdict.message) == (check, Stop.HOLDING, text)
    assert str(verdict) == text


def test_the_message_methods_give_the_verdicts_messages() -> None:
    sup = Supervisor(_cfg())
    assert sup.check_drives([0, 0x12, 0]) == "drive 2 fault bits 0x0012"
    assert sup.check_drives([0, 0, 0]) == "" and sup.drives_verdict([0, 0, 0]) is None
    assert sup.limit([math.nan, 2.0, 3.0]) == ([1.0, 2.0, 3.0],
                                               "non-finite command nan on actuator 1")
    assert sup.clip([2.0, 3.0, 4.0]) == ([2.0, 3.0, 4.0], None)
    assert sup.check_state((1.0, 1.0), (0.01, 0.0)) == ""


def test_a_verdict_is_a_frozen_value() -> None:
    v = Verdict("drives", "drive 1 fault bits 0x0001")
    with pytest.raises(AttributeError):
        v.message = "other"  # type: ignore[misc]
    assert v == Verdict("drives", "drive 1 fault bits 0x0001", Stop.HOLDING)


@pytest.mark.parametrize(("text", "stop"), [
    ("drives: ESTOP latched on drive 2", Stop.EMERGENCY),
    ("drives: emergency stop requested", Stop.EMERGENCY),
    ("drives: heartbeat lost on drive 1", Stop.HOLDING),
    ("interrupted (Ctrl-C): safe stop", Stop.HOLDING),
])
def test_a_worded_fault_needs_an_emergency_stop_only_when_it_says_so(text: str,
                                                                      stop: Stop) -> None:
    assert Verdict.of("drive backend", text).stop is stop
    assert is_emergency(text) is (stop is Stop.EMERGENCY)


# --- the order of the checks, on a cycle over stand-in devices ---------------------------

class _Dev:
    def __init__(self, status: Status, sample: object, fault: str = "") -> None:
        self.status, self.sample, self.fault = status, sample, fault

    def read(self, t: float) -> tuple[Status, object]:
        return self.status, self.sample


class _Drives:
    fault = ""

    def __init__(self, ok: bool = True, bits: tuple[int, ...] = (0, 0, 0),
                 measured: tuple[float, ...] = (5.0, 5.0, 5.0)) -> None:
        self.ok, self.bits, self.measured = ok, bits, measured

    def write(self, t: float, u: object) -> Status:
        return Status.OK if self.ok else Status.ERROR

    def fault_bits(self) -> tuple[int, ...]:
        return self.bits

    def measured_effort(self) -> tuple[float, ...]:
        return self.measured


def _cycle(enc: _Dev, trk: _Dev, drives: _Drives | None = None, condition: float = 1.0,
           u: tuple[float, ...] = (5.0, 5.0, 5.0), feasible: bool = True) -> Cycle:
    sup = Supervisor(_cfg(home_pose=None))
    state = SimpleNamespace(theta_k=(), hold_until_s=0.0)
    cmd = SimpleNamespace(u=list(u), condition=condition, feasible=feasible, saturated=0)
    law = SimpleNamespace(theta_k0=(), init_state=lambda *a: state,
                          update=lambda *a: (cmd, state))
    loop = SimpleNamespace(
        rig=SimpleNamespace(encoders=enc, tracker=trk, drives=drives or _Drives(), truth=None),
        sup=sup, law=law, period_s=1e-3, ref=([(1.0, 1.0)], [(0.0, 0.0)], [(0.0, 0.0)]),
        est=SimpleNamespace(update=lambda t, q, x, tc, th: (1.0, 1.0)), velocity_fn=None,
        log=None, progress=None, progress_every=500)
    c = Cycle(loop)  # type: ignore[arg-type]
    c.bind()
    return c


def _steps(c: Cycle) -> Verdict | None:
    return (c.sense(0.0) or c.estimate(0.0, 0) or c.decide(0.0, 0) or c.check(0.0)
            or c.act(0.0) or c.confirm())


_GOOD_ENC = EncoderSample(np.ones(3), 0.0)
_NAN_ENC = EncoderSample(np.array([1.0, math.nan, 1.0]), 0.0)
_GOOD_TRK = TrackerSample(np.array([1.0, 1.0]), 0.0, 1)
_NAN_TRK = TrackerSample(np.array([math.nan, 1.0]), 0.0, 1)


def test_sense_checks_the_encoder_sample_then_the_backends_then_the_camera() -> None:
    enc_fault, trk_fault = (_Dev(Status.FAULT, _NAN_ENC, "overcurrent"),
                            _Dev(Status.FAULT, None, "lost"))
    first = _steps(_cycle(enc_fault, trk_fault))
    assert first is not None and first.check == "encoders"  # the sample before its status
    enc_fault.sample = _GOOD_ENC
    assert _steps(_cycle(enc_fault, trk_fault)) == Verdict("encoder backend",
                                                           "encoders: overcurrent")
    assert _steps(_cycle(_Dev(Status.OK, _GOOD_ENC), trk_fault)) == Verdict(
        "tracker backend", "tracker: lost")
    v = _steps(_cycle(_Dev(Status.OK, _GOOD_ENC), _Dev(Status.OK, _NAN_TRK)))
    assert v is not None and v.check == "camera"
    assert _steps(_cycle(_Dev(Status.OK, _GOOD_ENC), _Dev(Status.OK, _GOOD_TRK))) is None


def test_check_speaks_on_the_condition_then_the_clip_then_the_feasibility() -> None:
    ok = (_Dev(Status.OK, _GOOD_ENC), _Dev(Status.OK, _GOOD_TRK))
    v = _steps(_cycle(*ok, condition=10.0, u=(math.nan, 5.0, 5.0)))
    assert v is not None and v.check == "command"
    v = _steps(_cycle(*ok, u=(math.nan, 5.0, 5.0), feasible=False))
    assert v is not None and v.check == "limits"
    c = _cycle(*ok, feasible=False)
    verdicts = [_steps(c) for _ in range(3)]
    assert verdicts[:2] == [None, None] and verdicts[2] is not None
    assert verdicts[2].check == "feasibility"


def test_after_the_write_the_fault_bits_come_before_the_slack() -> None:
    ok = (_Dev(Status.OK, _GOOD_ENC), _Dev(Status.OK, _GOOD_TRK))
    both = _Drives(bits=(0, 4, 0), measured=(0.1, 5.0, 5.0))
    assert _steps(_cycle(*ok, drives=both)) == Verdict("drives", "drive 2 fault bits 0x0004")
    c = _cycle(*ok, drives=_Drives(measured=(0.1, 5.0, 5.0)))
    v = _steps(c)
    assert v is not None and v.check == "slack"
    assert c.last_u == [5.0, 5.0, 5.0]  # the written command: the stop ramps from it
    refused = _cycle(*ok, drives=_Drives(ok=False, bits=(1, 0, 0)))
    assert _steps(refused) == Verdict("drive backend", "drives: write failed")
    assert refused.last_u == [5.0, 5.0, 5.0]  # still the hold: nothing was written


# --- on the sim rig: which cycles are recorded, and the stop each verdict takes -----------

def _loop(tmp_path: Path, drives_wrapper) -> tuple[ControlLoop, object]:  # noqa: ANN001
    b = build(load_scenario(duration_s=0.5))
    rig = open_backend(b)
    rig.configure()
    rig.drives = drives_wrapper(rig.drives)
    tmp_path.mkdir(parents=True, exist_ok=True)
    log = RunLog(tmp_path / "log.csv", log_columns(b.robot, b.law))
    loop = ControlLoop(rig, b.law, b.ref, b.period_s, b.supervisor,
                       TaskEstimator(b.robot, b.scenario.estimator), b.x_home, log,
                       LockstepClock(rig, b.period_s))
    return loop, b


class _Wrap:
    def __init__(self, inner: object) -> None:
        self.inner = inner

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(self.inner, name)


def test_a_fault_bit_after_the_write_is_recorded_and_a_refused_write_is_not(
        tmp_path: Path) -> None:
    class Bits(_Wrap):
        t = 0.0

        def write(self, t: float, u: object) -> Status:
            self.t = t
            return self.inner.write(t, u)

        def fault_bits(self) -> list[int]:
            return [0, 0x20, 0] if self.t >= 0.2 - 1e-9 else list(self.inner.fault_bits())

    loop, _ = _loop(tmp_path / "bits", Bits)
    r = loop.run(500)
    assert r.faults == ["t=0.201 s: drive 2 fault bits 0x0020"]
    assert r.verdict == Verdict("drives", "drive 2 fault bits 0x0020")
    assert r.cycles == 201 and r.stop_cycles == 2
    assert len(read_log(tmp_path / "bits" / "log.csv")["t_s"]) == 201 + 2  # + the ramp

    class Refusing(_Wrap):
        fault = "ESTOP latched on drive 1"

        def write(self, t: float, u: object) -> Status:
            return Status.ERROR if t >= 0.2 - 1e-9 else self.inner.write(t, u)

    loop, _ = _loop(tmp_path / "estop", Refusing)
    r = loop.run(500)
    assert r.faults == ["t=0.200 s: drives: ESTOP latched on drive 1"]
    assert r.verdict is not None and r.verdict.stop is Stop.EMERGENCY
    assert r.cycles == 200 and r.stop_cycles == 0  # no ramp: disabled at once
    assert len(read_log(tmp_path / "estop" / "log.csv")["t_s"]) == 200


def test_every_cycle_run_leaves_no_verdict(tmp_path: Path) -> None:
    loop, _ = _loop(tmp_path, _Wrap)
    r = loop.run(100)
    assert (r.cycles, r.faults, r.verdict, r.stop_cycles) == (100, [], None, 0)


def test_run_is_a_short_method_over_the_steps() -> None:
    src = inspect.getsource(ControlLoop.run)
    assert len(src.splitlines()) <= 40
    # the cycle's work lives in the named steps, not in run
    for step in ("sense", "estimate", "decide", "check", "act", "confirm", "record"):
        assert callable(getattr(Cycle, step))
        assert f".{step}(" not in src


@pytest.mark.parametrize("u", [[1.5, math.nan, 3.0], np.array([1.5, math.nan, 3.0]),
                               (1.5, math.inf, 3.0)])
def test_a_non_finite_command_is_a_fault_whatever_its_container(u: object) -> None:
    """A NaN inside otherwise in-limit values: replaced by limit_lo and reported, for a list
    (whose equality takes the same NaN object for equal) as for an array or a tuple."""
    out, verdict = Supervisor(_cfg()).clip(u)  # type: ignore[arg-type]
    assert out == [1.5, 1.0, 3.0]
    assert verdict is not None and verdict.check == "limits"
    assert verdict.message.startswith("non-finite command ") and "actuator 2" in verdict.message
