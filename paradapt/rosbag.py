"""A run as a ROS 2 bag: rosbag2 directory, MCAP storage, CDR, standard message types.

Written from a run directory (``log.csv``, every cycle; ``summary.json``, the faults;
``run.mcap``, the camera images of ``--tracker vision``) with the ``rosbags`` library
(pure Python, no ROS install; the optional extra ``rosbag``). ``paradapt run --bag DIR``
writes it when the run ends and ``paradapt export RUN_DIR --to rosbag2`` writes it from
a run already on disk: both read the same files, so they give the same bag.

Topics (every ``decimation``-th cycle and the last, 1 by default: one message per
cycle; the faults and images as they happened), ``header.stamp`` and the bag's receive time both the
run's own clock (s from the first cycle):

==============================  ==================================  =========================
topic                           type                                content
==============================  ==================================  =========================
``/paradapt/actuators``         ``sensor_msgs/msg/JointState``      per actuator: length (m
                                                                    or rad), rate (backward
                                                                    difference of the logged
                                                                    lengths, m/s or rad/s),
                                                                    effort sent (N or N·m)
``/paradapt/pose/estimated``    ``geometry_msgs/msg/PoseStamped``   X the controller used
                                                                    (camera measurement,
                                                                    estimated between frames)
``/paradapt/pose/reference``    ``geometry_msgs/msg/PoseStamped``   X_d
``/paradapt/pose/true``         ``geometry_msgs/msg/PoseStamped``   the plant's X (simulation)
``/paradapt/supervisor``        ``diagnostic_msgs/msg/DiagnosticArray``  OK, WARN (saturated or
                                                                    infeasible), ERROR (the
                                                                    fault, from its cycle on)
``/paradapt/faults``            ``diagnostic_msgs/msg/DiagnosticArray``  one message per fault
``/camera/{left,right}/image/   ``sensor_msgs/msg/CompressedImage`` JPEG pairs (``--tracker
compressed``                                                        vision``; as recorded)
==============================  ==================================  =========================

Poses: the robot's task axes named x, y, z go to ``pose.position`` (m); a robot whose
task coordinates are angles (the ARAS-Diamond's φ, γ) has them as a JointState on
``/paradapt/task/{estimated,reference,true}`` instead (rad), since a PoseStamped has no
place for them. The orientation is the identity.
"""

from __future__ import annotations

import base64
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

#: rosbag2 metadata version written (8: read by ROS 2 Iron and later)
BAG_VERSION: Literal[8] = 8


class BagError(ValueError):
    """The run directory cannot be exported (named), or the bag cannot be written."""


@dataclass
class BagReport:
    """What was written: topic → (type, message count)."""

    path: Path
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)
    decimation: int = 1
    cycles: int = 0


def _typestore() -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagError("writing a ROS 2 bag needs the optional 'rosbags' package: "
                       "pip install 'paradapt[rosbag]'") from None
    return get_typestore(Stores.ROS2_HUMBLE)


def _stamp(ts: Any, t_s: float) -> Any:
    ns = int(round(t_s * 1e9))
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000,
                                                     nanosec=ns % 1_000_000_000)


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _task_axes(cols: list[str]) -> tuple[list[str], str]:
    """The task axes and unit from the log's columns (``x_m``, ``x_d_m`` ... ``x_true_m``)."""
    for c in cols:
        m = re.fullmatch(r"e_(\w+?)_(m|rad)", c)
        if m:
            unit = m.group(2)
            axes = [re.fullmatch(rf"e_(\w+?)_{unit}", k).group(1)  # type: ignore[union-attr]
                    for k in cols if re.fullmatch(rf"e_\w+?_{unit}", k)]
            return axes, unit
    raise BagError("log.csv has no task error columns (e_<axis>_m or e_<axis>_rad)")


def _images(mcap_path: Path) -> list[tuple[str, float, str, bytes]]:
    """(side, run time s, format, JPEG bytes) of the camera channels of ``run.mcap``.

    ``run.mcap`` stamps its messages on the wall clock of their cycle; its first ``/pose``
    message is the run's first cycle (t = 0), which gives the offset back to run time.
    [] without images (or without a ``/pose`` message to place them)."""
    if not mcap_path.exists():
        return []
    from mcap.reader import make_reader

    raw: list[tuple[str, int, str, bytes]] = []
    t0_ns: int | None = None
    with open(mcap_path, "rb") as fh:
        reader = make_reader(fh)
        try:
            for _schema, channel, message in reader.iter_messages(
                    topics=["/pose", "/camera/left", "/camera/right"]):
                if channel.topic == "/pose":
                    if t0_ns is None or message.log_time < t0_ns:
                        t0_ns = message.log_time
                    continue
                obj = json.loads(message.data)
                raw.append((channel.topic.rsplit("/", 1)[1], message.log_time,
                            str(obj.get("format", "jpeg")), base64.b64decode(obj.get("data", ""))))
        except Exception:  # a run.mcap cut by a kill: the images up to there
            pass
    if t0_ns is None:
        return []
    return [(side, (ns - t0_ns) / 1e9, fmt, data) for side, ns, fmt, data in raw]


#: the largest run summary read, bytes (a summary is kilobytes; the log's cap is
#: hal.runlog.MAX_LOG_BYTES)
MAX_SUMMARY_BYTES = 1 << 24


def _read_run(run_dir: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(log, summary) of a run directory, each file first checked to be a regular file of
    bounded size (a FIFO or a device in their place is refused, never read: it could hang
    the export or fill the memory); ``run.mcap``, read later for the camera images, too."""
    from hal.runlog import check_log_file, read_log
    from hal.yamlfile import YamlFileError, check_regular, clip, decode_text, read_bytes

    try:
        check_log_file(run_dir / "log.csv")
        raw = read_bytes(run_dir / "summary.json", "run summary", MAX_SUMMARY_BYTES)
        text = decode_text(raw, run_dir / "summary.json", "run summary", "JSON")
        if (run_dir / "run.mcap").exists():
            check_regular(run_dir / "run.mcap", "run recording")
    except YamlFileError as exc:
        raise BagError(f"{run_dir}: {exc}; is it a paradapt run directory?") from None
    try:
        summary = json.loads(text)
    except ValueError as exc:
        raise BagError(f"{run_dir}: summary.json is not JSON ({clip(str(exc))})") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("faults", []), list):
        raise BagError(f"{run_dir}: summary.json is not a run summary (an object with a list "
                       f"of faults); found {type(summary).__name__}")
    try:
        log = read_log(run_dir / "log.csv")
    except (OSError, ValueError) as exc:
        raise BagError(f"{run_dir}: cannot read log.csv ({clip(str(exc))}); is it a paradapt "
                       "run directory?") from None
    if "t_s" not in log:
        raise BagError(f"{run_dir}: log.csv has no t_s column; is it a paradapt run directory?")
    return log, summary


def write_bag(run_dir: str | Path, bag_dir: str | Path, decimation: int = 1) -> BagReport:
    """Write the bag of the run in ``run_dir`` to ``bag_dir`` (must not exist).

    Raises:
        BagError: no or unreadable log.csv / summary.json, ``bag_dir`` exists, decimation
            < 1, or rosbags is not installed (each named).
    """
    run_dir = Path(run_dir)
    bag_dir = Path(bag_dir)
    if not isinstance(decimation, int) or decimation < 1:
        raise BagError(f"bag decimation {decimation!r}; allowed: an integer >= 1")
    if bag_dir.exists():
        raise BagError(f"{bag_dir} exists; a bag is written to a new directory (rosbag2's rule)")
    log, summary = _read_run(run_dir)
    ts = _typestore()
    from rosbags.rosbag2 import StoragePlugin, Writer

    T = ts.types  # noqa: N806
    JointState = T["sensor_msgs/msg/JointState"]  # noqa: N806
    PoseStamped = T["geometry_msgs/msg/PoseStamped"]  # noqa: N806
    Pose, Point, Quat = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Point"], \
        T["geometry_msgs/msg/Quaternion"]  # noqa: N806
    Header = T["std_msgs/msg/Header"]  # noqa: N806
    DArray, DStatus, KeyValue = T["diagnostic_msgs/msg/DiagnosticArray"], \
        T["diagnostic_msgs/msg/DiagnosticStatus"], T["diagnostic_msgs/msg/KeyValue"]  # noqa: N806
    CImage = T["sensor_msgs/msg/CompressedImage"]  # noqa: N806
    ser = ts.serialize_cdr

    cols = list(log)
    t = log["t_s"]
    n = len(t)
    axes, unit = _task_axes(cols)
    qcols = sorted((c for c in cols if re.fullmatch(r"q\d+_(m|rad)", c)),
                   key=lambda c: int(c[1:].split("_")[0]))
    ucols = sorted((c for c in cols if re.fullmatch(r"u\d+_(n|nm)", c)),
                   key=lambda c: int(c[1:].split("_")[0]))
    names = [f"actuator{i + 1}" for i in range(len(qcols))]
    q = np.column_stack([log[c] for c in qcols]) if qcols else np.zeros((n, 0))
    u = np.column_stack([log[c] for c in ucols]) if ucols else np.zeros((n, 0))
    qdot = np.zeros_like(q)
    if n > 1:
        dt = np.diff(t)
        dt[dt <= 0] = np.nan
        qdot[1:] = np.diff(q, axis=0) / dt[:, None]
        qdot = np.nan_to_num(qdot, nan=0.0)
    cartesian = set(axes) <= {"x", "y", "z"}
    series = {"estimated": [f"{a}_{unit}" for a in axes],
              "reference": [f"{a}_d_{unit}" for a in axes],
              "true": [f"{a}_true_{unit}" for a in axes]}
    series = {k: v for k, v in series.items() if all(c in log for c in v)}
    if "true" in series and all(np.all(np.isnan(log[c])) for c in series["true"]):
        del series["true"]
    faults = [str(f) for f in summary.get("faults", [])]
    fault_times = []
    for f in faults:
        m = re.match(r"t=\s*([-+0-9.eE]+) s", f)
        fault_times.append(float(m.group(1)) if m else (float(t[-1]) if n else 0.0))
    first_fault = min(fault_times) if fault_times else math.inf
    sat = log.get("saturated", np.zeros(n))
    feas = log.get("feasible", np.ones(n))
    images = _images(run_dir / "run.mcap")
    identity = Quat(x=0.0, y=0.0, z=0.0, w=1.0)
    report = BagReport(bag_dir, decimation=decimation, cycles=n)
    counts: dict[str, int] = {}

    try:
        writer = Writer(bag_dir, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        writer.open()
    except Exception as exc:
        raise BagError(f"cannot write the bag {bag_dir}: {exc}") from None
    try:
        conns: dict[str, Any] = {}

        def conn(topic: str, msgtype: str) -> Any:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                report.topics[topic] = (msgtype, 0)
            return conns[topic]

        def put(topic: str, msgtype: str, t_s: float, msg: Any) -> None:
            writer.write(conn(topic, msgtype), _ns(t_s), ser(msg, msgtype))
            counts[topic] = counts.get(topic, 0) + 1

        js_t = JointState.__msgtype__
        ps_t = PoseStamped.__msgtype__
        da_t = DArray.__msgtype__
        conn("/paradapt/actuators", js_t)
        for kind in series:
            conn(f"/paradapt/pose/{kind}" if cartesian else f"/paradapt/task/{kind}",
                 ps_t if cartesian else js_t)
        conn("/paradapt/supervisor", da_t)
        conn("/paradapt/faults", da_t)
        if images:
            for side in ("left", "right"):
                conn(f"/camera/{side}/image/compressed", CImage.__msgtype__)
        events: list[tuple[float, int, str, str, Any]] = []
        for j, (f, tf) in enumerate(zip(faults, fault_times, strict=True)):
            events.append((tf, 0, "/paradapt/faults", da_t, DArray(
                header=Header(stamp=_stamp(ts, tf), frame_id=""),
                status=[DStatus(level=DStatus.ERROR, name="paradapt/supervisor", message=f,
                                hardware_id=str(summary.get("backend", "")),
                                values=[KeyValue(key="index", value=str(j))])])))
        for side, ti, fmt, data in images:
            events.append((ti, 1, f"/camera/{side}/image/compressed", CImage.__msgtype__, CImage(
                header=Header(stamp=_stamp(ts, ti), frame_id=f"camera_{side}"), format=fmt,
                data=np.frombuffer(data, dtype=np.uint8))))
        events.sort(key=lambda e: (e[0], e[1]))
        ev = 0
        rows = list(range(0, n, decimation))
        if n and rows[-1] != n - 1:
            rows.append(n - 1)  # the last cycle always (the run's end, or its safe stop)
        for k in rows:
            tk = float(t[k])
            while ev < len(events) and events[ev][0] <= tk:
                put(events[ev][2], events[ev][3], events[ev][0], events[ev][4])
                ev += 1
            header = Header(stamp=_stamp(ts, tk), frame_id="base")
            put("/paradapt/actuators", js_t, tk, JointState(
                header=header, name=names, position=np.asarray(q[k], dtype=np.float64),
                velocity=np.asarray(qdot[k], dtype=np.float64),
                effort=np.asarray(u[k], dtype=np.float64)))
            for kind, cs in series.items():
                vals = [float(log[c][k]) for c in cs]
                if cartesian:
                    xyz = dict(zip(axes, vals, strict=True))
                    put(f"/paradapt/pose/{kind}", ps_t, tk, PoseStamped(header=header, pose=Pose(
                        position=Point(x=xyz.get("x", 0.0), y=xyz.get("y", 0.0), z=xyz.get("z", 0.0)),
                        orientation=identity)))
                else:
                    put(f"/paradapt/task/{kind}", js_t, tk, JointState(
                        header=header, name=list(axes), position=np.asarray(vals, dtype=np.float64),
                        velocity=np.zeros(0), effort=np.zeros(0)))
            if tk + 1e-12 >= first_fault:
                level, msg = DStatus.ERROR, "fault: " + faults[fault_times.index(first_fault)]
            elif sat[k] or not feas[k]:
                level = DStatus.WARN
                msg = "efforts saturated" if sat[k] else "tension distribution infeasible"
            else:
                level, msg = DStatus.OK, "active"
            put("/paradapt/supervisor", da_t, tk, DArray(header=header, status=[DStatus(
                level=level, name="paradapt/supervisor", message=msg,
                hardware_id=str(summary.get("backend", "")), values=[])]))
        while ev < len(events):
            put(events[ev][2], events[ev][3], events[ev][0], events[ev][4])
            ev += 1
        writer.close()
    except BaseException:
        try:
            writer.close()
        except Exception:
            pass
        raise
    for topic, (msgtype, _) in report.topics.items():
        report.topics[topic] = (msgtype, counts.get(topic, 0))
    return report


def play_command(bag_dir: str | Path) -> str:
    """The ROS 2 command that replays the bag into a ROS graph."""
    return f"ros2 bag play {bag_dir}"
