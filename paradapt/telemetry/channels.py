"""The telemetry's channels: their JSON schemas, and how a log row becomes messages.

:class:`Layout` maps the run log's columns (:func:`hal.loop.log_columns`) to the per-row
channels (``/pose``, ``/error``, ``/nu``, ``/tensions``, ``/estimates``, ``/encoders``,
``/supervisor``, ``/loop``) and builds their messages, as dictionaries
(:meth:`Layout.messages`) or directly as the JSON bytes the writer records
(:meth:`Layout.encode_messages`, the same bytes from templates made once);
:data:`IMAGE_CHANNELS` are the camera's. Non-finite numbers are JSON ``null``.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from hal.logcolumns import axis_unit

#: JSON schema of a timestamp as Foxglove reads it (``{sec, nsec}``)
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"},
                                          "nsec": {"type": "integer"}}}
#: a number; null where the value is not finite (JSON has no NaN: a lost measurement, a
#: ratio to a zero truth)
_NUM = {"type": ["number", "null"]}
#: one encoder for every message (json.dumps with options builds one per call)
_ENCODER = json.JSONEncoder(separators=(",", ":"))
_NAN = re.compile(r"(?<=[:\[,\s])(NaN|-?Infinity)(?=[,\]\}\s])")


def _obj(props: dict[str, Any], title: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": props}
    if title:
        out["title"] = title
    return out


def _nums(names: Iterable[str]) -> dict[str, Any]:
    return _obj({n: _NUM for n in names})


def stamp(ns: int) -> dict[str, int]:
    """A time in ns as Foxglove's ``{sec, nsec}``."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def encode_json(msg: dict[str, Any]) -> bytes:
    """JSON bytes of ``msg``, non-finite numbers as ``null`` (JSON has no NaN)."""
    text = _ENCODER.encode(msg)
    if "NaN" in text or "Infinity" in text:
        text = _NAN.sub("null", text)
    return text.encode()


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: topic, schema name, JSON schema."""

    topic: str
    schema_name: str
    schema: dict[str, Any]


@dataclass
class Layout:
    """How a log row (``columns`` order, :func:`hal.loop.log_columns`) becomes messages.

    Args:
        columns: the log's column names.
        axes: task axis names; unit: task unit suffix (m or rad).
        efforts: effort column names (``u1_n`` ...); limits: (lo, hi) per actuator.
        params: estimated parameter names; truth: their true values (None on hardware);
        box: (lo, hi) projection box per parameter.
        has_truth: whether the ``*_true_*`` columns hold the plant's state.
    """

    columns: Sequence[str]
    axes: Sequence[str]
    unit: str
    efforts: Sequence[str]
    limits: tuple[Sequence[float], Sequence[float]]
    params: Sequence[str]
    truth: dict[str, float] | None
    box: tuple[Sequence[float], Sequence[float]]
    has_truth: bool
    _ix: dict[str, int] = field(default_factory=dict, init=False, repr=False)
    _templates: dict[str, Any] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self._ix = {c: i for i, c in enumerate(self.columns)}
        u = self.unit
        ax = list(self.axes)
        ix = self._ix
        au = {a: axis_unit(a, u) for a in ax}  # an orientation axis is in rad
        self._meas = [(a, ix[f"{a}_{au[a]}"]) for a in ax]
        self._des = [(a, ix[f"{a}_d_{au[a]}"]) for a in ax]
        self._true = [(a, ix[f"{a}_true_{au[a]}"]) for a in ax]
        self._err = [(a, ix[f"e_{a}_{au[a]}"]) for a in ax]
        self._nu = [(a, ix[f"nu_{a}_{au[a]}_per_s"]) for a in ax]
        self._u = [(c.split("_")[0], ix[c]) for c in self.efforts]
        self._est = [(p, ix[f"est_{p}"]) for p in self.params]
        self._q = [(c.rsplit("_", 1)[0], i) for c, i in ix.items()
                   if re.fullmatch(r"q\d+_(m|rad)", c)]
        self._l = [(c.rsplit("_", 1)[0], i) for c, i in ix.items()
                   if re.fullmatch(r"l\d+_m", c)]
        self._sat = ix["saturated"]
        self._feas = ix["feasible"]
        self._late = ix.get("late_us")
        self._cycle = ix.get("cycle_us")
        self._lo = {p: float(v) for p, v in zip(self.params, self.box[0], strict=True)}
        self._hi = {p: float(v) for p, v in zip(self.params, self.box[1], strict=True)}
        self._limits = {"lo": [float(v) for v in self.limits[0]],
                        "hi": [float(v) for v in self.limits[1]]}

    @property
    def timing(self) -> bool:
        return self._late is not None

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON) to rebuild the layout in the writer process."""
        return {"columns": list(self.columns), "axes": list(self.axes), "unit": self.unit,
                "efforts": list(self.efforts),
                "limits": [list(map(float, self.limits[0])), list(map(float, self.limits[1]))],
                "params": list(self.params), "truth": self.truth,
                "box": [list(map(float, self.box[0])), list(map(float, self.box[1]))],
                "has_truth": self.has_truth}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Layout:
        return cls(columns=d["columns"], axes=d["axes"], unit=d["unit"], efforts=d["efforts"],
                   limits=(d["limits"][0], d["limits"][1]), params=d["params"],
                   truth=d["truth"], box=(d["box"][0], d["box"][1]), has_truth=d["has_truth"])

    def channels(self) -> list[ChannelSpec]:
        """The per-row channels of this layout (plus faults and images, always listed)."""
        ax = list(self.axes)
        pose = {"timestamp": _TIME, "measured": _nums(ax), "desired": _nums(ax)}
        err = {"timestamp": _TIME, **{a: _NUM for a in ax}, "norm": _NUM}
        if self.has_truth:
            pose["true"] = _nums(ax)
            err["true"] = _nums([*ax, "norm"])
        est: dict[str, Any] = {"timestamp": _TIME, "estimate": _nums(self.params),
                               "lower": _nums(self.params), "upper": _nums(self.params)}
        if self.truth is not None:
            est["truth"] = _nums(self.params)
            est["ratio"] = _nums(self.params)
        enc: dict[str, Any] = {"timestamp": _TIME, "q": _nums(n for n, _ in self._q)}
        if self._l:
            enc["cables"] = _nums(n for n, _ in self._l)
        eff_names = [n for n, _ in self._u]
        out = [
            ChannelSpec("/pose", "paradapt.Pose", _obj(pose, "task-space pose, SI")),
            ChannelSpec("/error", "paradapt.TrackingError", _obj(err, "X - X_d, SI")),
            ChannelSpec("/nu", "paradapt.Observer", _obj({"timestamp": _TIME, **{
                a: _NUM for a in ax}}, "observer state nu, SI per s")),
            ChannelSpec("/tensions", "paradapt.Efforts", _obj({
                "timestamp": _TIME, **{n: _NUM for n in eff_names},
                "u": {"type": "array", "items": _NUM},
                "limit_lo": {"type": "array", "items": _NUM},
                "limit_hi": {"type": "array", "items": _NUM},
                "saturated": {"type": "boolean"}, "feasible": {"type": "boolean"}},
                "efforts sent, N (N m for joints), with the saturation limits")),
            ChannelSpec("/estimates", "paradapt.Estimates", _obj(est, "parameter estimates, SI")),
            ChannelSpec("/encoders", "paradapt.Encoders", _obj(enc, "actuator lengths, m or rad")),
            ChannelSpec("/supervisor", "paradapt.Supervisor", _obj({
                "timestamp": _TIME, "state": {"type": "string",
                                              "enum": ["active", "safe_stop", "stopped"]},
                "state_code": {"type": "integer"}, "saturated": {"type": "boolean"},
                "feasible": {"type": "boolean"}, "fault": {"type": "string"}})),
            ChannelSpec("/faults", "paradapt.Fault", _obj({
                "timestamp": _TIME, "reason": {"type": "string"}})),
        ]
        if self.timing:
            out.append(ChannelSpec("/loop", "paradapt.LoopTiming", _obj({
                "timestamp": _TIME, "late_us": _NUM, "cycle_us": _NUM},
                "wake-up lateness and work time of each cycle, us")))
        return out

    def messages(self, row: Sequence[float], stopping: bool,
                 ns: int) -> list[tuple[str, dict[str, Any]]]:
        """The per-row messages of ``row`` stamped ``ns``."""
        ts = stamp(ns)
        meas = {a: row[i] for a, i in self._meas}
        des = {a: row[i] for a, i in self._des}
        err = {a: row[i] for a, i in self._err}
        err_msg: dict[str, Any] = {"timestamp": ts, **err,
                                   "norm": math.sqrt(sum(v * v for v in err.values()))}
        pose: dict[str, Any] = {"timestamp": ts, "measured": meas, "desired": des}
        if self.has_truth:
            tr = {a: row[i] for a, i in self._true}
            pose["true"] = tr
            te = {a: tr[a] - des[a] for a in tr}
            te["norm"] = math.sqrt(sum(v * v for v in te.values()))
            err_msg["true"] = te
        u = [row[i] for _, i in self._u]
        est = {p: row[i] for p, i in self._est}
        est_msg: dict[str, Any] = {"timestamp": ts, "estimate": est, "lower": self._lo,
                                   "upper": self._hi}
        if self.truth is not None:
            est_msg["truth"] = self.truth
            est_msg["ratio"] = {p: (v / self.truth[p] if self.truth[p] else None)
                                for p, v in est.items()}
        enc: dict[str, Any] = {"timestamp": ts, "q": {n: row[i] for n, i in self._q}}
        if self._l:
            enc["cables"] = {n: row[i] for n, i in self._l}
        sat, feas = bool(row[self._sat]), bool(row[self._feas])
        out = [
            ("/pose", pose), ("/error", err_msg),
            ("/nu", {"timestamp": ts, **{a: row[i] for a, i in self._nu}}),
            ("/tensions", {"timestamp": ts, **{n: row[i] for n, i in self._u}, "u": u,
                           "limit_lo": self._limits["lo"], "limit_hi": self._limits["hi"],
                           "saturated": sat, "feasible": feas}),
            ("/estimates", est_msg), ("/encoders", enc),
            ("/supervisor", {"timestamp": ts, "state": "safe_stop" if stopping else "active",
                             "state_code": 1 if stopping else 0, "saturated": sat,
                             "feasible": feas, "fault": ""}),
        ]
        if self._late is not None and self._cycle is not None:
            out.append(("/loop", {"timestamp": ts, "late_us": row[self._late],
                                  "cycle_us": row[self._cycle]}))
        return out


    def encode_messages(self, row: Sequence[float], stopping: bool,
                        ns: int) -> list[tuple[str, bytes]]:
        """``[(topic, encode_json(message)) for topic, message in messages(...)]``, the
        same bytes, built as text: every value of the row converted to JSON at once
        (one C-encoder call) and set into per-channel templates made once (the writer
        process spent ~0.2 ms a row building and encoding the seven dictionaries)."""
        tpl = self._templates or self._make_templates()
        text = _ENCODER.encode([float(v) for v in row])
        vals = text[1:-1].split(",")
        if "N" in text or "I" in text:  # NaN / ±Infinity: JSON null, as encode_json
            vals = [v if v[-1].isdigit() else "null" for v in vals]
        ts = f'{{"sec":{ns // 1_000_000_000},"nsec":{ns % 1_000_000_000}}}'
        err = [row[i] for _, i in self._err]
        sat = "true" if row[self._sat] else "false"
        feas = "true" if row[self._feas] else "false"
        out = [
            ("/pose", tpl["/pose"] % (ts, *[vals[i] for i in tpl["pose_ix"]])),
            ("/error", tpl["/error"] % (ts, *[vals[i] for _, i in self._err],
                                        _num(math.sqrt(sum(v * v for v in err))),
                                        *self._true_error(row))),
            ("/nu", tpl["/nu"] % (ts, *[vals[i] for _, i in self._nu])),
            ("/tensions", tpl["/tensions"] % (ts, *[vals[i] for _, i in self._u],
                                              ",".join([vals[i] for _, i in self._u]),
                                              sat, feas)),
            ("/estimates", tpl["/estimates"] % (ts, *[vals[i] for _, i in self._est],
                                                *self._ratios(row))),
            ("/encoders", tpl["/encoders"] % (ts, *[vals[i] for i in tpl["enc_ix"]])),
            ("/supervisor", tpl["/supervisor"] % (
                ts, '"safe_stop"' if stopping else '"active"', 1 if stopping else 0, sat,
                feas)),
        ]
        if self._late is not None and self._cycle is not None:
            out.append(("/loop", tpl["/loop"] % (ts, vals[self._late], vals[self._cycle])))
        return [(topic, msg.encode()) for topic, msg in out]

    def _true_error(self, row: Sequence[float]) -> list[str]:
        if not self.has_truth:
            return []
        te = [row[i] - row[j] for (_, i), (_, j) in zip(self._true, self._des, strict=True)]
        return [*map(_num, te), _num(math.sqrt(sum(v * v for v in te)))]

    def _ratios(self, row: Sequence[float]) -> list[str]:
        if self.truth is None:
            return []
        truth = self.truth
        return [_num(row[i] / truth[p]) if truth[p] else "null" for p, i in self._est]

    def _make_templates(self) -> dict[str, Any]:
        """The channels' JSON text with ``%s`` where each message's values go."""
        key = _ENCODER.encode

        def obj(names: Sequence[str]) -> str:
            return "{" + ",".join(f"{key(n)}:%s" for n in names) + "}"

        def const(v: Any) -> str:
            return encode_json(v).decode().replace("%", "%%")

        ax = list(self.axes)
        pose = '{"timestamp":%s,"measured":' + obj(ax) + ',"desired":' + obj(ax)
        pose_ix = [i for _, i in self._meas] + [i for _, i in self._des]
        err = '{"timestamp":%s,' + obj([*ax, "norm"])[1:-1]
        if self.has_truth:
            pose += ',"true":' + obj(ax)
            pose_ix += [i for _, i in self._true]
            err += ',"true":' + obj([*ax, "norm"])
        params = [p for p, _ in self._est]
        est = ('{"timestamp":%s,"estimate":' + obj(params) + ',"lower":' + const(self._lo)
               + ',"upper":' + const(self._hi))
        if self.truth is not None:
            est += ',"truth":' + const(self.truth) + ',"ratio":' + obj(params)
        enc = '{"timestamp":%s,"q":' + obj([n for n, _ in self._q])
        enc_ix = [i for _, i in self._q]
        if self._l:
            enc += ',"cables":' + obj([n for n, _ in self._l])
            enc_ix += [i for _, i in self._l]
        self._templates = {
            "/pose": pose + "}", "pose_ix": pose_ix, "/error": err + "}",
            "/nu": '{"timestamp":%s,' + obj(ax)[1:-1] + "}",
            "/tensions": ('{"timestamp":%s,' + obj([n for n, _ in self._u])[1:-1] + ',"u":[%s]'
                          + ',"limit_lo":' + const(self._limits["lo"]) + ',"limit_hi":'
                          + const(self._limits["hi"]) + ',"saturated":%s,"feasible":%s}'),
            "/estimates": est + "}", "/encoders": enc + "}", "enc_ix": enc_ix,
            "/supervisor": ('{"timestamp":%s,"state":%s,"state_code":%d,"saturated":%s,'
                            '"feasible":%s,"fault":""}'),
            "/loop": '{"timestamp":%s,"late_us":%s,"cycle_us":%s}',
        }
        return self._templates


def _num(v: float) -> str:
    """A number as JSON text (null when not finite, as :func:`encode_json` writes it)."""
    return repr(float(v)) if math.isfinite(v) else "null"


#: image channels (registered when the run has a camera)
IMAGE_CHANNELS = [
    ChannelSpec(f"/camera/{side}", "foxglove.CompressedImage", _obj({
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"}}, "foxglove.CompressedImage")) for side in ("left", "right")
] + [ChannelSpec("/camera/detections", "foxglove.ImageAnnotations", _obj({
    "points": {"type": "array", "items": _obj({
        "timestamp": _TIME, "type": {"type": "integer"},
        "points": {"type": "array", "items": _nums(["x", "y"])},
        "outline_color": _nums("rgba"), "thickness": _NUM})},
    "circles": {"type": "array", "items": _obj({
        "timestamp": _TIME, "position": _nums(["x", "y"]), "diameter": _NUM,
        "thickness": _NUM, "outline_color": _nums("rgba"), "fill_color": _nums("rgba")})}},
    "foxglove.ImageAnnotations"))]
