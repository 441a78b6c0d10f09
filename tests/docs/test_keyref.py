"""The key reference lists every key the validators accept, and nothing else.

Checked against the validators' behaviour, not against the tables the reference is made
from: every key of the shipped files is listed; every listed key is accepted where the
validator reads it; a key that is not listed is refused in every fixed section.
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from hal import cia402_config
from hal import config as hc
from paradapt import keyref, robotfile, scenario

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "docs" / "hooks"))


def leaves(data: Any, prefix: str = "") -> list[str]:
    """Every key path of a parsed YAML mapping (sections too), lists as ``[i]``."""
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            out.append(path)
            out += leaves(v, path)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            if isinstance(v, dict):
                out += leaves(v, f"{prefix}[{i}]")
    return out


def shipped_scenarios() -> list[dict[str, Any]]:
    out = [yaml.safe_load(scenario.default_file(r).read_text()) for r in ("kamal", "diamond")]
    out += [robotfile.default_scenario(p) for p in sorted((ROOT / "paradapt" / "robots").glob("*.yaml"))]
    return out


def test_every_key_of_the_shipped_files_is_listed() -> None:
    families = {
        "scenario": shipped_scenarios(),
        "hardware": [yaml.safe_load((ROOT / "deploy" / n).read_text())
                     for n in ("kamal-lab.yaml", "kamal-lab-cia402.yaml")],
        "robot": [yaml.safe_load(p.read_text())
                  for p in sorted((ROOT / "paradapt" / "robots").glob("*.yaml"))],
    }
    for family, files in families.items():
        keys = keyref.FAMILIES[family]()
        for data in files:
            missing = [k for k in leaves(data) if not keyref.is_documented(k, keys)]
            assert not missing, f"{family} keys accepted but not in the reference: {missing}"


def _default(path: str) -> object:
    """A value the validator accepts for a key the shipped file leaves out: the key's own
    default where a defaults table has it, else the low end of its range."""
    sec, _, rest = path.partition(".")
    tables = {"safety": scenario.SAFETY_DEFAULTS, "sensors": scenario.SENSOR_DEFAULTS}
    node: object = tables.get(sec, scenario.SECTION_DEFAULTS.get(sec))
    if not rest:
        return copy.deepcopy(scenario.SECTION_DEFAULTS.get(sec, {}))
    for part in rest.split("."):
        if not isinstance(node, dict) or part not in node:
            return scenario.RANGES.get(path, (0, 0, ""))[0]
        node = node[part]
    return copy.deepcopy(node)


def test_every_listed_scenario_key_is_accepted() -> None:
    base = yaml.safe_load(scenario.default_file("kamal").read_text())
    free = ("trajectory.", "gain_presets.", "initial_error.", "disturbance", "hardware")
    listed = [k.path for k in keyref.scenario_keys()]
    assert len(listed) == len(set(listed))
    for path in listed:
        if path.startswith(free) or "<" in path:
            continue
        data = copy.deepcopy(base)
        node = data
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        if last not in node:
            node[last] = _default(path)
        scenario.validate(data, source="test")  # accepted
    # the trajectory parameters are those its kinds accept
    from control.trajectories import PARAMS, make_trajectory
    for kind, params in PARAMS.items():
        for p in params:
            assert keyref.is_documented(f"trajectory.{p}", keyref.scenario_keys())
        with pytest.raises(ValueError, match="unknown key"):
            make_trajectory(kind, **{p: [0.0, 0.0] for p in params}, no_such_key=1)


@pytest.mark.parametrize("section", ["", "projection", "effort", "sensors", "safety",
                                     "adaptation", "startup"])
def test_a_scenario_key_not_listed_is_refused(section: str) -> None:
    data = yaml.safe_load(scenario.default_file("kamal").read_text())
    target = data if not section else data.setdefault(section, {})
    target["no_such_key"] = 1
    name = f"{section}.no_such_key" if section else "no_such_key"
    assert not keyref.is_documented(name, keyref.scenario_keys())
    with pytest.raises(scenario.ScenarioError, match="no_such_key"):
        scenario.validate(data, source="test")


def test_every_listed_hardware_key_is_accepted() -> None:
    for key in keyref.hardware_keys():
        if not key.example or "<" in key.path:
            continue
        value = yaml.safe_load(key.example)
        if key.path.startswith("hardware.cia402."):
            sub = key.path.removeprefix("hardware.cia402.")
            cia402_config.parse_cia402(keyref._nest(sub, value), 1)
        else:
            hc.parse_config(keyref._nest(key.path, value))


@pytest.mark.parametrize("section", [s for s in hc.SECTIONS if "<" not in str(hc.SECTIONS[s])])
def test_a_hardware_key_not_listed_is_refused(section: str) -> None:
    data = keyref._nest(f"{section}.no_such_key" if section else "no_such_key", 1)
    with pytest.raises(hc.HardwareConfigError, match="no_such_key"):
        hc.parse_config(data)
    assert not keyref.is_documented(f"{section}.no_such_key", keyref.hardware_keys())


@pytest.mark.parametrize("sub", ["no_such_key", "drives[].no_such_key"])
def test_a_cia402_key_not_listed_is_refused(sub: str) -> None:
    with pytest.raises(hc.HardwareConfigError, match="no_such_key"):
        cia402_config.parse_cia402(keyref._nest(sub, 1), 1)
    assert not keyref.is_documented(f"hardware.cia402.{sub}", keyref.hardware_keys())


def test_every_key_set_of_the_validators_is_in_its_sections_table() -> None:
    """A new section added to a validator (a ``*_KEYS`` set) without its entry in
    ``SECTIONS`` would be missing from the reference."""
    for module, table in ((hc, hc.SECTIONS), (robotfile, robotfile.SECTIONS)):
        for name in dir(module):
            value = getattr(module, name)
            if name.endswith("_KEYS") and isinstance(value, set | tuple | frozenset):
                assert any(set(value) == set(v) for v in table.values()), \
                    f"{module.__name__}.{name} is not in its SECTIONS table"


@pytest.mark.parametrize("section", [s for s in robotfile.SECTIONS if "<" not in s])
def test_a_robot_file_key_not_listed_is_refused(section: str) -> None:
    data = yaml.safe_load((ROOT / "paradapt" / "robots" / "planar4.yaml").read_text())
    node: Any = data
    for part in [p for p in section.split(".") if p]:
        node = node[part[:-2]][0] if part.endswith("[]") else node[part]
    node["no_such_key"] = 1
    # refused, naming the key (the workspace names its two keys instead)
    with pytest.raises(robotfile.RobotFileError, match="no_such_key|lo: .*hi:"):
        robotfile.parse_description(yaml.safe_dump(data), "test.yaml")


def test_a_page_naming_a_key_that_does_not_exist_fails() -> None:
    pytest.importorskip("mkdocs")
    import keys

    text = ("Set `--set sensors.camera_noise_m=2e-4` or `safety.hold`, "
            "`hardware.loop.cpu`, `hardware.cia402.drives[0].eds`, `initial_error.c`, "
            "and `sensors.no_such_key`, `hardware.can.speed`.")
    assert keys.unknown_keys(text) == ["sensors.no_such_key", "hardware.can.speed"]
