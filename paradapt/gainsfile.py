"""Gains files: what ``paradapt tune`` writes and ``paradapt run --gains FILE`` reads.

A gains file is a YAML mapping ``{robot, controller, gains}`` (``objective`` and ``note``
informational), read by the project's strict reader (:mod:`hal.yamlfile`), every gain
checked against :data:`GAIN_RANGES`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from hal.yamlfile import YamlFileError, load_file
from paradapt.scenario import GAIN_KEYS, ScenarioError

#: allowed values of each gain (both ends included unless noted): what a gains file and a
#: tune search range are checked against
GAIN_RANGES: dict[str, tuple[float, float, str]] = {
    "K1": (1e-6, 1e6, "> 0, 1/s"),
    "K2": (1e-6, 1e6, "> 0, 1/s"),
    "delta": (1e-6, 1e6, "> 0, 1/s (observer bandwidth)"),
    "rho": (0.0, 1e3, ">= 0"),
    "Gamma": (0.0, 1e6, ">= 0 (dynamic adaptation)"),
    "gamma_k": (0.0, 1e3, ">= 0 (kinematic adaptation)"),
}
#: the preset name a gains file's gains get in the scenario (scenario.yaml records them)
FILE_PRESET = "from_file"



class GainsFileError(ScenarioError):
    """A gains file is unreadable or holds a gain out of range; the message says which."""


def check_gains(gains: Any, where: str) -> dict[str, Any]:
    """Check a gains mapping: exactly :data:`GAIN_KEYS`, each a number or a list of
    numbers inside :data:`GAIN_RANGES` (the lengths are checked against the robot when
    the run is built)."""
    if not isinstance(gains, dict):
        raise GainsFileError(f"{where}: gains must be a mapping with keys {list(GAIN_KEYS)}")
    diff = sorted(set(gains) ^ set(GAIN_KEYS))
    if diff:
        raise GainsFileError(f"{where}: gains must have exactly the keys {list(GAIN_KEYS)} "
                             f"(differs in {diff})")
    out: dict[str, Any] = {}
    for k in GAIN_KEYS:
        v = gains[k]
        vals = v if isinstance(v, list) else [v]
        lo, hi, meaning = GAIN_RANGES[k]
        if not vals:
            raise GainsFileError(f"{where}: {k} is an empty list")
        for x in vals:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise GainsFileError(f"{where}: {k}={v!r} must be finite numbers in [{lo:g}, {hi:g}]"
                                     f" ({meaning})")
            if not lo <= x <= hi:
                raise GainsFileError(f"{where}: {k}={x!r} out of range: allowed [{lo:g}, {hi:g}]"
                                     f" ({meaning})")
        out[k] = [float(x) for x in vals] if isinstance(v, list) else float(v)
    return out


def looks_like_gains_file(value: str | None) -> bool:
    """``--gains`` names a file (rather than a preset) when it ends in .yaml/.yml or exists."""
    if not value:
        return False
    return value.endswith((".yaml", ".yml")) or Path(value).is_file()


def load_gains_file(path: str | Path) -> dict[str, Any]:
    """Read and check a gains file; returns ``{"robot", "controller", "gains"}``.

    Raises:
        GainsFileError: unreadable, not YAML, unknown keys, or a gain out of range.
    """
    from control.laws import LAWS

    src = Path(path)
    try:
        data = load_file(src, "--gains file")
    except YamlFileError as exc:
        raise GainsFileError(str(exc)) from None
    if not isinstance(data, dict):
        raise GainsFileError(f"--gains {src}: a gains file is a mapping with keys robot, "
                             "controller, gains")
    extra = sorted(set(data) - {"robot", "controller", "gains", "objective", "note"})
    if extra:
        raise GainsFileError(f"--gains {src}: unknown key(s) {extra}; allowed: robot, controller, "
                             "gains (objective, note: informational)")
    robot = data.get("robot")
    if robot not in ("kamal", "diamond"):
        raise GainsFileError(f"--gains {src}: robot={robot!r} not allowed; allowed: kamal, diamond")
    ctrl = data.get("controller")
    if ctrl not in LAWS:
        raise GainsFileError(f"--gains {src}: controller={ctrl!r} not allowed; allowed: "
                             f"{', '.join(LAWS)}")
    return {"robot": robot, "controller": ctrl,
            "gains": check_gains(data.get("gains"), f"--gains {src}")}


def gains_file_overrides(path: str | Path) -> tuple[dict[str, Any], str]:
    """What ``paradapt run --gains FILE`` sets: the direct overrides (a preset named
    after the file, selected, and the file's controller) and the file's robot."""
    g = load_gains_file(path)
    name = FILE_PRESET
    return ({f"gain_presets.{name}": {g["controller"]: g["gains"]}, "gains": name,
             "controller": g["controller"]}, g["robot"])


def write_gains_file(path: Path, robot: str, controller: str, gains: dict[str, Any],
                     note: str = "", objective: float | None = None) -> Path:
    """Write a gains file that :func:`load_gains_file` reads back."""
    data: dict[str, Any] = {"robot": robot, "controller": controller,
                            "gains": {k: gains[k] for k in GAIN_KEYS}}
    if objective is not None:
        data["objective"] = float(objective)
    if note:
        data["note"] = note
    path.write_text("# paradapt gains file: paradapt run --gains " + path.name + "\n"
                    + yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path
