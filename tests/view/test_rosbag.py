"""Every run as a ROS 2 bag: ``paradapt run --bag DIR`` and ``paradapt export --to rosbag2``,
read back with rosbags (topics, types, counts, stamps, values), the same bag both ways."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

# the 'rosbag' extra, which the 'test' extra includes: not skipped when absent
from rosbags import rosbag2
from rosbags.typesys import Stores, get_typestore

from paradapt.cli import EXIT_FAULT, EXIT_OK, EXIT_USAGE, main

TS = get_typestore(Stores.ROS2_HUMBLE)
TOPICS = {
    "/paradapt/actuators": "sensor_msgs/msg/JointState",
    "/paradapt/pose/estimated": "geometry_msgs/msg/PoseStamped",
    "/paradapt/pose/reference": "geometry_msgs/msg/PoseStamped",
    "/paradapt/pose/true": "geometry_msgs/msg/PoseStamped",
    "/paradapt/supervisor": "diagnostic_msgs/msg/DiagnosticArray",
    "/paradapt/faults": "diagnostic_msgs/msg/DiagnosticArray",
}


def _read(bag: Path) -> dict[str, list[tuple[int, object, bytes]]]:
    out: dict[str, list[tuple[int, object, bytes]]] = {}
    with rosbag2.Reader(bag) as rd:
        assert sorted(p.suffix for p in Path(bag).iterdir()) == [".mcap", ".yaml"]
        for c in rd.connections:
            assert c.msgtype == TOPICS.get(c.topic, c.msgtype)
            out.setdefault(c.topic, [])
            assert c.ext.serialization_format == "cdr"
        for c, t, raw in rd.messages():
            out[c.topic].append((t, TS.deserialize_cdr(raw, c.msgtype), bytes(raw)))
    return out


def _stamp_ns(msg: object) -> int:
    st = msg.header.stamp  # type: ignore[attr-defined]
    return st.sec * 1_000_000_000 + st.nanosec


def _run(tmp_path: Path, *extra: str) -> tuple[int, Path, Path]:
    out, bag = tmp_path / "run", tmp_path / "bag"
    status = main(["run", "--backend", "odrive", "--interface", "virtual", "--lockstep",
                   "--duration", "0.5", "--no-plots", "--quiet", "--out", str(out),
                   "--bag", str(bag), *extra])
    return status, out, bag


def test_run_bag_reads_back_with_every_cycle(tmp_path: Path) -> None:
    status, out, bag = _run(tmp_path)
    assert status == EXIT_OK
    assert (bag / "metadata.yaml").is_file()
    msgs = _read(bag)
    assert set(msgs) == set(TOPICS)
    log = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    cycles = json.loads((out / "summary.json").read_text())["loop"]["cycles"]
    assert cycles == len(log) == 500
    for topic in TOPICS:
        n = 0 if topic == "/paradapt/faults" else cycles
        assert len(msgs[topic]) == n, topic
    for topic, items in msgs.items():
        stamps = [t for t, _, _ in items]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False)), topic  # monotonic
        for t, m, _ in items:
            assert _stamp_ns(m) == t  # header.stamp: the run's own clock, as the bag time
    # values: the log's, at the log's times
    t_ns = np.round(log[:, 0] * 1e9).astype(int)
    assert [t for t, _, _ in msgs["/paradapt/actuators"]] == list(t_ns)
    js = [m for _, m, _ in msgs["/paradapt/actuators"]]
    assert js[0].name == ["actuator1", "actuator2", "actuator3"]
    q = np.array([m.position for m in js])
    u = np.array([m.effort for m in js])
    np.testing.assert_array_equal(q, log[:, 15:18])
    np.testing.assert_array_equal(u, log[:, 9:12])
    rate = np.array([m.velocity for m in js])
    np.testing.assert_allclose(rate[1:], np.diff(log[:, 15:18], axis=0) / 1e-3, rtol=1e-6, atol=1e-9)
    est = np.array([[m.pose.position.x, m.pose.position.y] for _, m, _ in msgs["/paradapt/pose/estimated"]])
    np.testing.assert_array_equal(est, log[:, 1:3])
    ref = np.array([[m.pose.position.x, m.pose.position.y] for _, m, _ in msgs["/paradapt/pose/reference"]])
    np.testing.assert_array_equal(ref, log[:, 3:5])
    levels = {m.status[0].level for _, m, _ in msgs["/paradapt/supervisor"]}
    assert levels <= {b"\x00", b"\x01", 0, 1}  # OK / WARN only: no fault


def test_export_of_the_run_dir_gives_the_same_bag(tmp_path: Path) -> None:
    status, out, bag = _run(tmp_path)
    assert status == EXIT_OK
    again = tmp_path / "exported"
    assert main(["export", str(out), "--to", "rosbag2", "--out", str(again)]) == EXIT_OK
    a, b = _read(bag), _read(again)
    assert {k: [(t, raw) for t, _, raw in v] for k, v in a.items()} == \
        {k: [(t, raw) for t, _, raw in v] for k, v in b.items()}
    # the default destination is inside the run directory
    assert main(["export", str(out), "--to", "rosbag2"]) == EXIT_OK
    assert (out / "rosbag2" / "metadata.yaml").is_file()


def test_decimation_and_faults(tmp_path: Path) -> None:
    status, out, bag = _run(tmp_path, "--bag-decimation", "10", "--inject", "bus-off@0.3")
    assert status == EXIT_FAULT
    s = json.loads((out / "summary.json").read_text())
    rows = len(np.loadtxt(out / "log.csv", delimiter=",", skiprows=1))
    assert rows == 302  # up to the fault, then the 2 cycles of the safe stop
    msgs = _read(bag)
    # every 10th cycle and the last
    assert [t for t, _, _ in msgs["/paradapt/actuators"]] == \
        [k * 1_000_000 for k in range(0, rows, 10)] + [301_000_000]
    faults = msgs["/paradapt/faults"]
    assert len(faults) == 1
    assert faults[0][1].status[0].message == s["faults"][0]
    assert faults[0][0] == 300_000_000  # at the fault's time
    sup = msgs["/paradapt/supervisor"]
    after = [m.status[0] for t, m, _ in sup if t >= 300_000_000]
    assert after and all(st.level in (2, b"\x02") and "CAN bus-off" in st.message for st in after)


def test_bad_bag_options_are_refused_before_the_run(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    status, out, _ = _run(tmp_path)
    assert status == EXIT_USAGE and not out.exists()
    assert main(["run", "--bag", str(tmp_path / "b2"), "--bag-decimation", "0", "--quiet",
                 "--out", str(tmp_path / "r2")]) == EXIT_USAGE
    assert main(["export", str(tmp_path), "--to", "rosbag2"]) == EXIT_USAGE  # no log.csv
    assert main(["export", str(tmp_path), "--to", "ros1"]) == EXIT_USAGE


def test_vision_run_carries_the_camera_images(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    out, bag = tmp_path / "run", tmp_path / "bag"
    assert main(["run", "--tracker", "vision", "--duration", "0.5", "--no-plots", "--quiet",
                 "--out", str(out), "--bag", str(bag)]) == EXIT_OK
    with open(out / "run.mcap", "rb") as fh:
        recorded = sum(1 for _ in make_reader(fh).iter_messages(topics=["/camera/left"]))
    assert recorded >= 2
    msgs = _read(bag)
    for side in ("left", "right"):
        imgs = msgs[f"/camera/{side}/image/compressed"]
        assert len(imgs) == recorded
        for t, m, _ in imgs:
            assert m.format == "jpeg" and bytes(m.data[:2]) == b"\xff\xd8"  # a JPEG
            assert 0 <= t <= 500_000_000 and _stamp_ns(m) == t
            assert m.header.frame_id == f"camera_{side}"
    # the first pair is the first cycle's (the camera delivers from t = 0)
    assert msgs["/camera/left/image/compressed"][0][0] == 0


def test_angular_task_coordinates_go_to_joint_states(tmp_path: Path) -> None:
    """A robot whose task axes are angles (the ARAS-Diamond's φ, γ): JointState, not Pose."""
    from paradapt.rosbag import write_bag

    run = tmp_path / "run"
    run.mkdir()
    cols = ["t_s", "phi_rad", "gamma_rad", "phi_d_rad", "gamma_d_rad", "e_phi_rad", "e_gamma_rad",
            "u1_nm", "u2_nm", "q1_rad", "q2_rad", "phi_true_rad", "gamma_true_rad", "saturated",
            "feasible"]
    rows = [[k * 1e-3, 0.1 + k, 0.2, 0.1, 0.2, k, 0.0, 1.0, -1.0, 0.5 * k, 0.0, 0.1, 0.2, 0, 1]
            for k in range(4)]
    (run / "log.csv").write_text(",".join(cols) + "\n" + "".join(
        ",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    (run / "summary.json").write_text(json.dumps({"faults": [], "backend": "sim"}))
    rep = write_bag(run, tmp_path / "bag")
    assert rep.topics["/paradapt/task/estimated"] == ("sensor_msgs/msg/JointState", 4)
    assert "/paradapt/pose/estimated" not in rep.topics
    msgs = _read(tmp_path / "bag")
    est = [m for _, m, _ in msgs["/paradapt/task/estimated"]]
    assert est[2].name == ["phi", "gamma"] and list(est[2].position) == [2.1, 0.2]
    act = [m for _, m, _ in msgs["/paradapt/actuators"]]
    assert list(act[3].position) == [1.5, 0.0] and list(act[3].velocity) == [500.0, 0.0]
    assert list(act[0].effort) == [1.0, -1.0]


def _copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for name in ("log.csv", "summary.json", "scenario.yaml"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


@pytest.mark.parametrize(("name", "make", "words"), [
    ("summary.json", "fifo", "summary.json': is a FIFO (named pipe), not a regular file"),
    ("log.csv", "fifo", "is not a run directory: no log.csv in it"),
    ("run.mcap", "fifo", "run.mcap': is a FIFO (named pipe), not a regular file"),
    ("summary.json", b"\x00\x01binary", "NUL byte"),
    ("summary.json", b"[1, 2]", "not a run summary"),
    ("summary.json", b"{\"faults\": 3}", "not a run summary"),
    ("summary.json", b"{not json", "summary.json is not JSON"),
    ("summary.json", None, "cannot read it"),
    ("log.csv", b"a,b\n1,2\n", "no t_s column"),
])
def test_export_refuses_a_hostile_run_directory_naming_the_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, make: object,
        words: str) -> None:
    """A FIFO (which would hang a reader), binary or foreign content, or a missing summary
    in the run directory: refused with the file named, exit 2, no bag written."""
    import os

    src = tmp_path / "src"
    assert main(["run", "--duration", "0.05", "--no-plots", "--quiet", "--out", str(src)]) == EXIT_OK
    run = _copy_run(src, tmp_path / "run")
    (run / name).unlink(missing_ok=True)
    if make == "fifo":
        os.mkfifo(run / name)
    elif isinstance(make, bytes):
        (run / name).write_bytes(make)
    capsys.readouterr()
    bag = tmp_path / "bag"
    assert main(["export", str(run), "--to", "rosbag2", "--out", str(bag)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert not bag.exists()
