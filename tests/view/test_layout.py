"""The shipped Foxglove layout refers only to channels and fields a run publishes."""

from __future__ import annotations

import json
import re
from pathlib import Path

from hal.loop import log_columns
from paradapt.experiment import build
from paradapt.scenario import load_scenario
from paradapt.telemetry import IMAGE_CHANNELS, layout_for

LAYOUT = Path(__file__).resolve().parents[2] / "deploy" / "foxglove" / "paradapt-kamal.json"


def _panels(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict) and {"first", "second", "direction"} <= node.keys()
    return _panels(node["first"]) + _panels(node["second"])


def _resolves(schema: dict, fields: list[str]) -> bool:
    node = schema
    for f in fields:
        m = re.fullmatch(r"(\w+)(\[(\d+)\])?", f)
        if m is None or m.group(1) not in node.get("properties", {}):
            return False
        node = node["properties"][m.group(1)]
        if m.group(2):
            if node.get("type") != "array":
                return False
            node = node["items"]
    return True


def test_layout_paths_exist_in_the_published_schemas() -> None:
    doc = json.loads(LAYOUT.read_text())
    panels = _panels(doc["layout"])
    assert sorted(panels) == sorted(doc["configById"])
    kinds = {p.split("!")[0] for p in panels}
    assert {"Plot", "StateTransitions", "RawMessages", "Image"} <= kinds
    b = build(load_scenario())
    specs = layout_for(b, log_columns(b.robot, b.law), has_truth=True).channels() + IMAGE_CHANNELS
    schemas = {s.topic: s.schema for s in specs}
    paths = []
    for cfg in doc["configById"].values():
        paths += [p["value"] for p in cfg.get("paths", [])]
        if "xAxisPath" in cfg:
            paths.append(cfg["xAxisPath"]["value"])
        if "topicPath" in cfg:
            paths.append(cfg["topicPath"])
        if "imageMode" in cfg:
            paths.append(cfg["imageMode"]["imageTopic"])
            paths += list(cfg["imageMode"].get("annotations", {}))
    assert len(paths) >= 15
    for path in paths:
        topic, _, rest = path.partition(".")
        assert topic in schemas, f"{path}: no channel {topic}"
        if rest:
            assert _resolves(schemas[topic], rest.split(".")), f"{path}: no such field"
