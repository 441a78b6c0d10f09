"""Options and helpers shared by ``run`` and ``compare``."""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path
from typing import Any

from paradapt.cli import ConfigError
from paradapt.scenario import Scenario, ScenarioError, load_scenario


def add_scenario_options(p: argparse.ArgumentParser, controller: bool = True) -> None:
    p.add_argument("--robot", type=robot_arg, default=None, metavar="ROBOT",
                   help="kamal | diamond | a robot description file (*.yaml, see "
                   "paradapt/robots/; runs its derived default scenario) (default: kamal, or "
                   "the scenario file's)")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML (default: the robot's shipped one)")
    if controller:
        from control.laws import LAWS

        p.add_argument("--controller", choices=list(LAWS),
                       help="theorem1 (the paper's law, position feedback only), remark1 "
                       "(Slotine-Li, needs velocity: sim only), nominal (law 7, no "
                       "adaptation), pd (gravity compensation); theorem1_friction, "
                       "remark1_friction, nominal_friction: the same with the friction "
                       "section's terms (docs/paper/friction.md)")
    p.add_argument("--gains", metavar="PRESET|FILE", help="gain preset (default | paper) or a "
                   "gains YAML file such as paradapt tune's best_gains.yaml")
    p.add_argument("--duration", type=float, metavar="S", help="experiment length, s")
    p.add_argument("--seed", type=int, help="seed of every random stream")
    p.add_argument("--backend", help="sim | can | serial | cia402 | odrive (or an entry-point backend)")
    p.add_argument("--tracker", choices=["ideal", "vision"], help="sim tracker")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario field (dotted keys, YAML values); repeatable")
    p.add_argument("--out", metavar="DIR", help="output directory, created if missing; must "
                   "be empty (default ./runs/<timestamp>-..., unique)")
    p.add_argument("--overwrite", action="store_true",
                   help="let --out name a non-empty directory: it is emptied first")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def robot_arg(value: str) -> str:
    """``--robot``: a registered robot name or a description file that exists."""
    if value in ("kamal", "diamond"):
        return value
    if value.lower().endswith((".yaml", ".yml")):
        from hal.yamlfile import YamlFileError, check_regular

        try:  # not opened here: the description is read (and capped) when it is loaded
            check_regular(value, "robot description")
        except YamlFileError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value
    raise argparse.ArgumentTypeError(f"{value!r}: allowed kamal, diamond or a description "
                                     "file *.yaml")


def scenario_from_args(args: argparse.Namespace, **extra: Any) -> Scenario:
    direct = {"controller": getattr(args, "controller", None), "gains": args.gains,
              "duration_s": args.duration, "seed": args.seed, "backend": args.backend,
              "tracker": args.tracker, **extra}
    file_robot = None
    try:
        if args.gains:  # (paradapt.tune, and the sweep module it needs, only for --gains)
            from paradapt.gainsfile import gains_file_overrides, looks_like_gains_file
        if args.gains and looks_like_gains_file(args.gains):  # --gains FILE: a preset
            file_direct, file_robot = gains_file_overrides(args.gains)
            if direct.get("controller") not in (None, file_direct["controller"]):
                raise ScenarioError(f"--gains {args.gains} holds {file_direct['controller']} gains; "
                                    f"--controller {direct['controller']} needs its own")
            direct = {**direct, **file_direct}
        scn = load_scenario(robot=args.robot, path=args.scenario, overrides=args.set, **direct)
    except ScenarioError as exc:
        raise ConfigError(str(exc)) from None
    if file_robot is not None and file_robot != scn.robot:
        raise ConfigError(f"--gains {args.gains} holds gains for robot {file_robot}; this run's "
                          f"robot is {scn.robot}")
    return scn


def out_dir(args: argparse.Namespace, suffix: str = "") -> Path:
    if args.out:
        return Path(args.out)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}{suffix}"


class Progress:
    """A live status line on stderr: sim time, error, effort range.

    On a terminal the line is rewritten in place every 0.5 s of run time; when stderr is
    a file or a pipe (CI, systemd's journal) a plain line is written every 5 s instead.
    """

    def __init__(self, duration_s: float, unit: str, quiet: bool, label: str = "") -> None:
        self.duration_s = duration_s
        self.k, self.u = (1e3, "mm") if unit == "m" else (57.29577951308232, "deg")
        self.quiet = quiet
        self.label = label
        self.tty = sys.stderr.isatty()
        self.every_s = 0.5 if self.tty else 5.0
        self._next_s = 0.0
        self.lo = float("inf")
        self.hi = float("-inf")

    def __call__(self, k: int, t: float, err: tuple, u: list) -> None:
        if self.quiet:
            return
        self.lo = min(self.lo, *u)
        self.hi = max(self.hi, *u)
        if t + 1e-9 < self._next_s:
            return
        self._next_s = t + self.every_s
        e = ", ".join(f"{self.k * v:+7.2f}" for v in err)
        line = (f"{self.label}t={t:6.2f}/{self.duration_s:.1f} s  e=[{e}] {self.u}  "
                f"u∈[{self.lo:.1f}, {self.hi:.1f}]")
        sys.stderr.write(f"\r{line}   " if self.tty else f"{line}\n")
        sys.stderr.flush()

    def done(self) -> None:
        if not self.quiet and self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()
