"""``--can-log``: a capture of a virtual-CAN run replays with python-can's player and
decodes with cantools and the shipped DBC to the tensions and encoder counts of log.csv."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_bridge.capture import decode_capture, python_can_config
from paradapt.cli import EXIT_USAGE, main
from tests.hal._hw import built, run_hw
from tests.hal._rt import check_realtime_run

DBC = Path(__file__).resolve().parents[2] / "firmware_bridge" / "paradapt.dbc"
N = 3


def capture_run(tmp_path: Path, ext: str, duration_s: float = 0.3) -> tuple[dict, dict, Path, dict]:
    cap = tmp_path / f"bus{ext}"
    s, log, rig, _ = run_hw(tmp_path, "can", {"interface": "virtual", "lockstep": True,
                                              "can_log": str(cap)}, duration_s=duration_s)
    import json

    return s, log, cap, json.loads((tmp_path / "run.json").read_text())


@pytest.mark.parametrize("ext", [".blf", ".asc", ".log"])
def test_capture_decodes_to_the_logged_tensions_and_counts(tmp_path: Path, ext: str) -> None:
    s, log, cap, info = capture_run(tmp_path, ext)
    assert not s["faults"]
    rows = len(log["t_s"])
    assert rows == 300
    frames = list(decode_capture(cap, DBC))
    # every frame the link counted, and nothing else
    sent = [f for f in frames if not f[0].is_rx]
    recv = [f for f in frames if f[0].is_rx]
    assert len(sent) == s["bus"]["frames_sent"] and len(recv) == s["bus"]["frames_received"]
    assert info["can_log"] == {"path": str(cap), "frames": len(frames), "dropped": 0,
                               "write_errors": 0}
    mpc = 2 * math.pi * 0.03 / (4 * 30000)  # the scenario's drum and encoder, m per count
    for i in range(1, N + 1):
        cmd = [sig for m, name, sig in frames if name == f"COMMAND_{i}"]
        # the enable at the holding tension, one command per logged cycle, the disable
        assert len(cmd) == rows + 2
        assert cmd[0]["ENABLE"] == 1 and cmd[-1]["ENABLE"] == 0
        run = cmd[1:-1]
        assert all(c["ENABLE"] == 1 for c in run)
        # current [A] x torque constant 0.3 N m/A / drum radius 0.03 m = tension [N];
        # the wire's unit is 1 mA = 0.01 N, so within half a unit of the logged tension
        tension = np.array([c["CURRENT_SETPOINT"] for c in run]) * 0.3 / 0.03
        np.testing.assert_allclose(tension, log[f"u{i}_n"], rtol=0, atol=0.005 + 1e-9)
        fb = [sig for m, name, sig in frames if name == f"FEEDBACK_{i}"]
        assert len(fb) == rows + 2
        counts = np.array([f["ENCODER_COUNT"] for f in fb[:rows]], dtype=float)
        # the length of cycle k comes from the feedback of the tick before it
        q = log[f"q{i}_m"]
        np.testing.assert_allclose(q[0] + (counts - counts[0]) * mpc, q, rtol=0, atol=2e-8)
        # the cables moved (hundreds of counts while the start-up holds the home pose):
        # the comparison has content
        assert np.ptp(counts) > 100


def test_capture_replays_with_python_cans_player(tmp_path: Path) -> None:
    _, _, cap, info = capture_run(tmp_path, ".blf", duration_s=0.1)
    n = info["can_log"]["frames"]
    # python-can's player reads the file (to its own in-process virtual bus)
    res = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay",
                          "--ignore-timestamps", str(cap)], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    # and what it does, in this process: LogReader + MessageSync onto a virtual bus
    with can.Bus(interface="virtual", channel="paradapt-replay") as tx, \
            can.Bus(interface="virtual", channel="paradapt-replay") as rx:
        with can.LogReader(str(cap)) as reader:
            for msg in can.MessageSync(reader, timestamps=False):
                tx.send(msg)
        got = []
        while (m := rx.recv(timeout=0)) is not None:
            got.append(m)
    assert len(got) == n
    ids = {m.arbitration_id for m in got}
    assert {0x201, 0x202, 0x203, 0x181, 0x182, 0x183} <= ids


def test_candump_log_decodes_with_the_cantools_command(tmp_path: Path) -> None:
    """The docs' command: `python -m cantools decode firmware_bridge/paradapt.dbc < bus.log`."""
    _, log, cap, _ = capture_run(tmp_path, ".log", duration_s=0.1)
    res = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC)],
                         stdin=cap.open(), capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert sum(":: COMMAND_1(" in ln for ln in lines) == len(log["t_s"]) + 2
    assert sum(":: FEEDBACK_3(" in ln for ln in lines) == len(log["t_s"]) + 2


def test_bad_capture_paths_and_backends_are_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    base = ["run", "--backend", "can", "--interface", "virtual", "--duration", "0.1", "--quiet",
            "--no-plots", "--out", str(tmp_path / "o")]
    assert main([*base, "--can-log", str(tmp_path / "bus.pcap")]) == EXIT_USAGE
    assert "extension '.pcap' unknown; allowed: .blf, .asc, .log" in capsys.readouterr().err
    assert main([*base, "--can-log", str(tmp_path / "no" / "bus.blf")]) == EXIT_USAGE
    assert "does not exist" in capsys.readouterr().err
    assert main(["run", "--duration", "0.1", "--quiet", "--no-plots", "--out",
                 str(tmp_path / "p"), "--can-log", str(tmp_path / "x.blf")]) == EXIT_USAGE
    assert "needs --backend can" in capsys.readouterr().err
    assert not (tmp_path / "x.blf").exists()


def test_python_can_configuration_is_honoured_without_interface(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from paradapt.backends import compose_can_rig as open_can_rig

    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)
    assert python_can_config() == {}
    b = built("can", 0.1)
    # nothing configured: the lab's hardware path (socketcan, the stereo cameras) as before
    with pytest.raises(ValueError, match="stereo tracker needs hardware.calibration"):
        open_can_rig(b)
    # ~/.canrc, as python-can users write it
    (home / ".canrc").write_text("[default]\ninterface = virtual\nchannel = from-canrc\n")
    assert python_can_config() == {"interface": "virtual", "channel": "from-canrc"}
    rig = open_can_rig(b, lockstep=True)
    assert (rig.info["config"].can_interface, rig.info["config"].can_channel) == (
        "virtual", "from-canrc")
    # the environment comes before the file, as in python-can; --interface before both
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    rig = open_can_rig(b, lockstep=True)
    assert rig.info["config"].can_channel == "from-env"
    rig = open_can_rig(b, interface="virtual", channel="given", lockstep=True)
    assert rig.info["config"].can_channel == "given"
    monkeypatch.setenv("CAN_INTERFACE", "no-such-interface")
    with pytest.raises(ValueError, match="python-can configuration"):
        open_can_rig(b)


def test_a_python_can_configured_run_goes_through_the_cli(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.delenv("CAN_CHANNEL", raising=False)
    out = tmp_path / "run"
    code = main(["run", "--backend", "can", "--duration", "0.2", "--quiet", "--no-plots",
                 "--out", str(out)])
    # a real-time run: a stall of this shared machine may end it in a correct safe stop
    # (exit 3); what must hold at any speed is that python-can's configuration chose the
    # virtual bus and the run talked over it
    s = check_realtime_run(out)  # skips on an explained machine stall
    assert code == 0
    assert s["bus"]["frames_sent"] > 0 and s["bus"]["frames_received"] > 0


def test_homing_records_its_frames_too(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    cap = tmp_path / "home.asc"
    assert main(["home", "--can-log", str(cap)]) == 0
    names = [name for _, name, _ in decode_capture(cap, DBC)]
    assert names.count("COMMAND_1") > 100 and names.count("FEEDBACK_3") > 100
    assert main(["home", "--backend", "serial", "--port", "sim", "--can-log",
                 str(tmp_path / "x.asc")]) == EXIT_USAGE
    assert "needs --backend can" in capsys.readouterr().err
