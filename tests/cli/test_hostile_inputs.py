"""Hostile input files through every command that reads one, each command in its own
process under a 1 GiB address-space limit and a 60 s alarm (a refusal is immediate; the
bounds only catch a runaway read, an alias bomb or a combinatorial allocation).

Every case must exit 2, name the problem on stderr, print no traceback, and leave the
working directory — made read-only, and listed before and after, since the tests run
as root and permissions alone would not stop a write — exactly as it was.

The commands run in children forked from one bounded worker (tests/cli/_bounded_worker.py)
that has imported the CLI once: the limit and the alarm are per child, the import cost
is paid once per module.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from tests.cli._bounded import DATA, KINDS, Worker, make_hostile, refused

FAST = ["--quiet", "--no-plots"]


def _run_dir(kind: str, d: Path, hostile: str) -> Path:
    """A run directory with a log and ``hostile`` (a file of the run) made hostile."""
    run = d / "run"
    run.mkdir(parents=True)
    (run / "log.csv").write_text("t_s,x_m,e_x_m\n0.0,0.0,0.0\n")
    make_hostile(kind, run, hostile)
    return run


#: command -> (the argv for a hostile path H (a file name ending as the command expects))
COMMANDS: dict[str, tuple[str, Callable[[Path], list[str]]]] = {
    "describe": ("robot.yaml", lambda h: ["describe", str(h)]),
    "workspace": ("robot.yaml", lambda h: ["workspace", str(h), "--out", "ws"]),
    "import-caspr": ("bodies.xml", lambda h: ["import-caspr", str(h),
                                              str(DATA / "box8_cables.xml"), "--out", "r.yaml"]),
    "run --robot": ("robot.yaml", lambda h: ["run", "--robot", str(h), *FAST]),
    "run --set robot=": ("robot.yaml", lambda h: ["run", "--set", f"robot={h}", *FAST]),
    "run --scenario": ("scenario.yaml", lambda h: ["run", "--scenario", str(h), *FAST]),
    "run --gains": ("gains.yaml", lambda h: ["run", "--gains", str(h), *FAST]),
    "run --config": ("lab.yaml", lambda h: ["run", "--config", str(h), "--interface",
                                            "virtual", *FAST]),
    "compare --scenario": ("scenario.yaml", lambda h: ["compare", "--scenario", str(h), *FAST]),
    "sweep": ("sweep.yaml", lambda h: ["sweep", str(h), *FAST]),
    "tune": ("tune.yaml", lambda h: ["tune", str(h), "--quiet"]),
    "doctor --config": ("lab.yaml", lambda h: ["doctor", "--config", str(h)]),
    "home --config": ("lab.yaml", lambda h: ["home", "--config", str(h)]),
    "home --scenario": ("scenario.yaml", lambda h: ["home", "--backend", "can", "--scenario",
                                                    str(h)]),
    "calibrate --from": ("calib.yaml", lambda h: ["calibrate", "--from", str(h), "--out",
                                                  "c.yaml", "--json", "c.json"]),
    "plot": ("", lambda h: ["plot", str(h)]),
    "margins": ("margins.yaml", lambda h: ["margins", str(h), "--out", "m", "--quiet"]),
    "export": ("", lambda h: ["export", str(h), "--to", "rosbag2", "--out", "bag"]),
}


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_hostile_file_is_refused_before_anything_is_created(worker: Worker, tmp_path: Path,
                                                            command: str, kind: str) -> None:
    name, argv = COMMANDS[command]
    if command in ("plot", "export"):
        h = _run_dir(kind, tmp_path / "in", "scenario.yaml" if command == "plot" else "summary.json")
        yaml_words = KINDS[kind][0]
        if command == "export" and kind == "alias-bomb":
            yaml_words = "summary.json is not JSON"  # JSON has no aliases to expand
    else:
        h = make_hostile(kind, tmp_path / "in", name)
        yaml_words = KINDS[kind][1 if name.endswith(".xml") else 0]
    if command == "calibrate --from" and kind == "directory":
        yaml_words = "expected left.yaml and right.yaml"  # a directory is a ROS pair's form
    if command == "calibrate --from" and kind == "alias-bomb":
        yaml_words = "uses YAML anchors or aliases"  # ROS and Kalibr files never need them
    refused(worker, tmp_path, argv(h), yaml_words)


# ------------------------------------------------------------------ sweeps too large to build

SWEEP_1E6 = """base: {robot: kamal}
axes:
  seed: {range: [0, 999], num: 1000}
  duration_s: {range: [1.0, 2.0], num: 1000}
"""

TUNE_1E6 = """base: {robot: kamal}
controller: theorem1
search:
  rho: {range: [0.3, 5.0], log: true}
scenarios:
  axes:
    seed: {range: [0, 999], num: 1000}
    duration_s: {range: [1.0, 2.0], num: 1000}
  design: cartesian
trials: 2
"""


@pytest.mark.parametrize("command,text", [("sweep", SWEEP_1E6), ("tune", TUNE_1E6)])
def test_a_million_point_sweep_is_refused_from_its_size(worker: Worker, tmp_path: Path,
                                                        command: str, text: str) -> None:
    spec = tmp_path / "in" / f"{command}.yaml"
    spec.parent.mkdir()
    spec.write_text(text)
    refused(worker, tmp_path, [command, str(spec), "--quiet"],
            "has 1e+06 points; allowed at most 10000", "--max-points")
    # with the limit raised the size is still computed first: lhs samples * cross
    lhs = tmp_path / "in" / "lhs.yaml"
    lhs.write_text("base: {robot: kamal}\ndesign: lhs\nsamples: 1000000\ncross: [seed]\n"
                   "axes:\n  duration_s: {range: [1.0, 2.0]}\n  seed: [1, 2, 3]\n")
    if command == "sweep":
        refused(worker, tmp_path, ["sweep", str(lhs), "--quiet", "--max-points", "2000000"],
                "has 3e+06 points; allowed at most 2000000")
