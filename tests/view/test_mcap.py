"""run.mcap: every run's typed channels, read back with the mcap reader."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from hal.runlog import read_log
from paradapt.cli import main

PER_ROW = ("/pose", "/error", "/nu", "/tensions", "/estimates", "/encoders", "/supervisor")


def read_mcap(path: Path) -> tuple[dict[str, list], dict[str, dict]]:
    """topic -> [(log_time, message)], topic -> JSON schema, from an mcap reader."""
    msgs: dict[str, list] = {}
    schemas: dict[str, dict] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "json"
            assert schema.encoding == "jsonschema"
            schemas[channel.topic] = json.loads(schema.data)
            msgs.setdefault(channel.topic, []).append((message.log_time,
                                                       json.loads(message.data)))
    return msgs, schemas


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("mcap")
    out = {}
    for name, extra in (("rec", []), ("dec1", ["--mcap-decimation", "1"]),
                        ("plain", ["--no-mcap"])):
        out[name] = base / name
        assert main(["run", "--duration", "1.5", "--quiet", "--no-plots", "--out",
                     str(out[name]), *extra]) == 0
    return out


@pytest.mark.parametrize("name, dec", [("rec", 10), ("dec1", 1)])
def test_counts_schemas_and_poses_match_the_log(runs: dict[str, Path], name: str,
                                                dec: int) -> None:
    d = runs[name]
    log = read_log(d / "log.csv")
    rows = len(log["t_s"])
    msgs, schemas = read_mcap(d / "run.mcap")
    # every dec-th cycle and the last one (1500 rows: 0, 10, ..., 1490, and 1499)
    expected = math.ceil(rows / dec) + (1 if (rows - 1) % dec else 0)
    for topic in PER_ROW:
        extra = 1 if topic == "/supervisor" else 0  # the final 'stopped' state
        assert len(msgs[topic]) == expected + extra, topic
    assert "/faults" not in msgs  # no fault in this run
    info = json.loads((d / "run.json").read_text())["telemetry"]
    assert info["dropped_rows"] == 0 and info["rows_seen"] == rows and not info["errors"]
    assert info["mcap"]["messages"]["/pose"] == expected
    # every message is valid against its channel's schema (an independent validator)
    for topic, items in msgs.items():
        jsonschema.Draft202012Validator.check_schema(schemas[topic])
        v = jsonschema.Draft202012Validator(schemas[topic])
        for _, m in items:
            v.validate(m)
    # monotonic time, one cycle's period times the decimation apart
    pose = msgs["/pose"]
    t = np.array([lt for lt, _ in pose], dtype=np.int64)
    assert np.all(np.diff(t) > 0)
    assert np.diff(t)[0] == pytest.approx(dec * 1e6, abs=2)  # ns
    ts = pose[0][1]["timestamp"]
    assert ts["sec"] * 1_000_000_000 + ts["nsec"] == t[0]
    # the first and last pose are the CSV's first and last rows
    for (_, m), i in ((pose[0], 0), (pose[-1], rows - 1)):
        for a in ("x", "y"):
            assert m["measured"][a] == pytest.approx(log[f"{a}_m"][i], rel=1e-8, abs=1e-12)
            assert m["desired"][a] == pytest.approx(log[f"{a}_d_m"][i], rel=1e-8, abs=1e-12)
            assert m["true"][a] == pytest.approx(log[f"{a}_true_m"][i], rel=1e-8, abs=1e-12)
    # a middle record: tensions, estimates with truth and box, encoders, error
    k = len(pose) // 2
    row = k * dec
    tm = msgs["/tensions"][k][1]
    assert tm["u"] == pytest.approx([log[f"u{i}_n"][row] for i in (1, 2, 3)], rel=1e-8)
    assert tm["limit_lo"] == [2.0, 2.0, 2.0] and tm["limit_hi"] == [80.0, 80.0, 80.0]
    em = msgs["/estimates"][k][1]
    assert em["estimate"]["c"] == pytest.approx(log["est_c"][row], rel=1e-8)
    # the simulated robot's true parameters (the robot as built, not the description)
    assert em["truth"] == json.loads((d / "summary.json").read_text())["true_parameters"]
    assert em["lower"]["c"] < em["estimate"]["c"] < em["upper"]["c"]
    assert msgs["/encoders"][k][1]["q"]["q2"] == pytest.approx(log["q2_m"][row], rel=1e-8)
    assert msgs["/error"][k][1]["x"] == pytest.approx(log["e_x_m"][row], rel=1e-8, abs=1e-15)
    states = [m["state"] for _, m in msgs["/supervisor"]]
    assert set(states[:-1]) == {"active"} and states[-1] == "stopped"


def test_recording_changes_nothing_in_the_run(runs: dict[str, Path]) -> None:
    a = json.loads((runs["rec"] / "summary.json").read_text())
    b = json.loads((runs["plain"] / "summary.json").read_text())
    assert not (runs["plain"] / "run.mcap").exists()
    for key in a:
        if key == "wall_time_s":
            continue
        np.testing.assert_allclose(np.array(_flat(a[key])), np.array(_flat(b[key])),
                                   rtol=1e-12, atol=0, err_msg=key)
    assert (runs["rec"] / "log.csv").read_bytes() == (runs["plain"] / "log.csv").read_bytes()


def _flat(v: object) -> list:
    if isinstance(v, dict):
        return [x for k in sorted(v) for x in [hash(k) % 1000, *_flat(v[k])]]
    if isinstance(v, list | tuple):
        return [x for item in v for x in _flat(item)]
    if isinstance(v, str):
        return [hash(v) % 1000]
    if isinstance(v, bool) or v is None:
        return [float(bool(v))]
    return [float(v)]  # type: ignore[arg-type]


def test_a_fault_is_recorded_with_its_reason(tmp_path: Path) -> None:
    out = tmp_path / "fault"
    # a tracking-error limit the paper's start-up transient exceeds (its estimates 10 % off
    # the nominal values, released at once): a supervised safe stop
    assert main(["run", "--duration", "1", "--quiet", "--no-plots", "--out", str(out),
                 "--set", "startup.mode=paper", "--set", "safety.max_error=0.01",
                 "--set", "initial_error.c=0.1", "--set", "initial_error.d=-0.1"]) == 3
    msgs, _ = read_mcap(out / "run.mcap")
    (t_f, fault), = msgs["/faults"]
    summary = json.loads((out / "summary.json").read_text())
    assert fault["reason"] == summary["faults"][0]
    states = [m["state"] for _, m in msgs["/supervisor"]]
    assert states[-1] == "stopped" and "safe_stop" in states
    assert msgs["/supervisor"][-1][1]["fault"] == summary["faults"][0]


def read_truncated(path: Path) -> list[tuple[str, int]]:
    """(topic, log_time) of every message readable from an MCAP cut short by a kill."""
    from mcap.records import Channel, Message

    out = []
    topics: dict[int, str] = {}
    with path.open("rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    out.append((topics[rec.channel_id], rec.log_time))
        except Exception:  # noqa: BLE001 - the cut record at the end
            pass
    return out


def _kill_a_running_realtime_run(out: Path) -> int | None:
    """Start a real-time CAN run, SIGKILL it after ~1 s of cycles; the kill's wall time
    in ns, or None when the run ended by itself first (a safe stop on this shared VM's
    stalls, e.g. an encoder step after the host stalled)."""
    cmd = [sys.executable, "-m", "paradapt.cli", "run", "--backend", "can", "--interface",
           "virtual", "--duration", "30", "--quiet", "--no-plots", "--out", str(out),
           "--set", "safety.encoder_stale_cycles=200"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        # wait until the MCAP file itself holds more than 30 poses (its writer thread
        # flushes every 0.25 s, later on a loaded machine): what is killed is a run whose
        # file had data, so what the test reads back is what the kill must not lose
        mcap = out / "run.mcap"
        while time.monotonic() < deadline and proc.poll() is None:
            if mcap.exists() and sum(t == "/pose" for t, _ in read_truncated(mcap)) > 30:
                break
            time.sleep(0.05)
        if proc.poll() is not None:
            return None
        kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        return kill_ns
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.slow
def test_a_sigkilled_realtime_run_leaves_a_readable_mcap(tmp_path: Path) -> None:
    ended = []
    for attempt in range(5):
        out = tmp_path / f"killed{attempt}"
        kill_ns = _kill_a_running_realtime_run(out)
        if kill_ns is not None:
            break
        ended += json.loads((out / "summary.json").read_text())["faults"]
    else:
        raise AssertionError(f"five real-time runs ended by themselves before the kill: {ended}")
    msgs = read_truncated(out / "run.mcap")
    pose = [t for topic, t in msgs if topic == "/pose"]
    assert len(pose) > 30  # 100 Hz of the 1 kHz loop, for ~0.5 s
    assert kill_ns - max(pose) <= 1_000_000_000, f"{(kill_ns - max(pose)) / 1e9:.3f} s"
    assert {"/loop", "/tensions", "/estimates"} <= {topic for topic, _ in msgs}


@pytest.mark.slow
def test_vision_runs_record_decimated_camera_images_with_detections(tmp_path: Path) -> None:
    import base64

    import cv2

    out = tmp_path / "vision"
    assert main(["run", "--tracker", "vision", "--duration", "0.5", "--quiet", "--no-plots",
                 "--out", str(out), "--image-decimation", "5"]) == 0
    msgs, schemas = read_mcap(out / "run.mcap")
    # 100 fps for 0.5 s: pairs 0..49, every 5th recorded
    for topic in ("/camera/left", "/camera/right", "/camera/detections"):
        assert len(msgs[topic]) == 10, topic
    assert schemas["/camera/left"]["title"] == "foxglove.CompressedImage"
    t_img = [lt for lt, _ in msgs["/camera/left"]]
    assert np.all(np.diff(t_img) > 0)
    np.testing.assert_allclose(np.diff(t_img), 0.05e9, atol=1e3)  # 5 frames at 100 fps
    for (_, img), (_, det) in zip(msgs["/camera/left"], msgs["/camera/detections"],
                                  strict=True):
        assert img["format"] == "jpeg" and img["frame_id"] == "left"
        pix = cv2.imdecode(np.frombuffer(base64.b64decode(img["data"]), np.uint8),
                           cv2.IMREAD_UNCHANGED)
        assert pix.shape[:2] == (720, 1280)
        (circle,) = det["circles"]
        u, v = circle["position"]["x"], circle["position"]["y"]
        # the detection sits on the bright marker of the image it annotates
        patch = pix[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3]
        assert patch.mean() > pix.mean() + 50
    info = json.loads((out / "run.json").read_text())["telemetry"]
    assert info["images_sent"] == 10 and info["dropped_images"] == 0


def test_diamond_messages_are_valid_too(tmp_path: Path) -> None:
    """39 parameters, some with zero truth (their ratio is null), torques in N m."""
    out = tmp_path / "diamond"
    assert main(["run", "--robot", "diamond", "--duration", "0.2", "--quiet", "--no-plots",
                 "--out", str(out)]) == 0
    msgs, schemas = read_mcap(out / "run.mcap")
    for topic, items in msgs.items():
        v = jsonschema.Draft202012Validator(schemas[topic])
        for _, m in items:
            v.validate(m)
    est = msgs["/estimates"][0][1]
    assert len(est["estimate"]) == 39
    assert any(r is None for r in est["ratio"].values())
    log = read_log(out / "log.csv")
    assert msgs["/pose"][-1][1]["measured"]["phi"] == pytest.approx(log["phi_rad"][-1], rel=1e-8)
