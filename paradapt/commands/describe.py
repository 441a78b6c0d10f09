"""``paradapt describe ROBOT.yaml``: what a robot description was understood as — DOF,
cables and actuators, redundancy, parameters, and whether the platform can be held at
home with every tension in its limits."""

from __future__ import annotations

import argparse

import numpy as np

from paradapt.cli import EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("describe", help="print what a robot description file describes",
                       description=__doc__)
    p.add_argument("robot_file", metavar="ROBOT.yaml")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from control.distribution import distribute_wrench
    from paradapt.robotfile import RobotFileError, load_robot

    try:
        robot = load_robot(args.robot_file)
    except RobotFileError as exc:
        raise ConfigError(str(exc)) from None
    d = robot.desc
    nom = robot.nominal_parameters()
    kinds = {"xy": "planar point mass", "xyth": "planar rigid body (x, y, th)",
             "xyz": "spatial rigid body (x, y, z + rotation vector about home)"}
    print(f"robot: {d.name} ({d.source})")
    print(f"  platform: {kinds[d.kind]}; n = {robot.n} task coordinates "
          f"({', '.join(robot.task_axes)}); mass {d.mass_kg:g} kg")
    print(f"  cables: {robot.mc} on m = {robot.m} actuators; redundancy m - n = "
          f"{robot.m - robot.n}")
    for i, c in enumerate(d.cables):
        a = d.actuators[c.actuator]
        print(f"    {i + 1}. {c.name}: anchor {list(c.anchor)}, attachment {list(c.attachment)} "
              f"m, actuator {c.actuator + 1} [{a.tension_min_n:g}, {a.tension_max_n:g}] N, "
              f"drum {a.drum_radius_m:g} m")
    print(f"  uncertain geometry (adapted): {len(robot.kin_names)} parameters"
          + (f": {', '.join(robot.kin_names)}" if len(robot.kin_names) <= 12 else
             f" ({', '.join(robot.kin_names[:6])}, ...)"))
    print(f"  dynamic parameters: {', '.join(robot.dyn_names)} = "
          f"{[round(float(v), 6) for v in nom.dyn]}")
    home = robot.home
    zero = np.zeros(robot.n)
    w = robot.dyn_regressor(home, zero, zero, zero) @ nom.dyn
    try:
        u, ok = distribute_wrench(robot.wrench_matrix(home, nom), w, robot.effort_min,
                                  robot.effort_max)
    except np.linalg.LinAlgError:
        u, ok = np.full(robot.m, np.nan), False
    print(f"  home {[round(float(v), 6) for v in home]}: "
          + (f"feasible, tensions {[round(float(v), 2) for v in u]} N" if ok else
             "NOT feasible: no tensions in limits hold the platform there"))
    print(f"  workspace box: lo {list(d.workspace_lo)}, hi {list(d.workspace_hi)}")
    return EXIT_OK
