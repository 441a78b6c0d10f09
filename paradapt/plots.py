"""The figures of a run, like the paper's Figs. 4–6, as matplotlib ``Figure`` objects.

Each ``*_figure`` function builds one :class:`matplotlib.figure.Figure` directly (no
pyplot state, no backend switched at import), so a notebook can call it and show the
figure, and a command can save it in any format matplotlib writes (png, svg, pdf).
``paradapt run``, ``paradapt compare`` and ``paradapt plot`` all go through
:func:`run_figures` and :func:`save_figures`; :func:`load_run` rebuilds the inputs from
a run directory's files alone (``log.csv``, ``scenario.yaml``, and ``summary.json`` /
``run.json`` when they exist), so a killed or copied run can be plotted.

Example (a notebook)::

    from paradapt.plots import load_run, run_figures
    figs = run_figures(*load_run("runs/20261216-101500-kamal-theorem1"))
    figs["error"]          # displayed by IPython
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from control.robots.base import RobotModel
from hal.logcolumns import axis_unit
from hal.yamlfile import YamlFileError, clip, load_file

#: size cap of a run's scenario.yaml read by ``plot``, bytes
MAX_SCENARIO_BYTES = 1 << 20


#: figure names, in the order they are written (``<name>.<format>``)
FIGURES = ("error", "path", "efforts", "estimates")
#: output formats ``paradapt plot --format`` accepts
FORMATS = ("png", "svg", "pdf")

Logs = Mapping[str, Mapping[str, np.ndarray]]


def _scale(robot: RobotModel) -> tuple[float, str]:
    return (1e3, "mm") if robot.task_unit == "m" else (180.0 / np.pi, "deg")


def error_figure(robot: RobotModel, logs: Logs) -> Figure:
    """Fig. 4: tracking error per task axis against time, one line per run (true error
    where the log has the truth, else the estimated one)."""
    unit = robot.task_unit
    k, su = _scale(robot)
    fig = Figure(figsize=(7, 2.4 * robot.n))
    axes = fig.subplots(robot.n, 1, sharex=True, squeeze=False)[:, 0]
    for name, log in logs.items():
        for i, a in enumerate(robot.task_axes):
            au = axis_unit(a, unit)
            err = log[f"{a}_true_{au}"] - log[f"{a}_d_{au}"]
            if not np.all(np.isfinite(err)):
                err = log[f"e_{a}_{au}"]
            axes[i].plot(log["t_s"], k * err, lw=0.8, label=name)
    for i, a in enumerate(robot.task_axes):
        axes[i].set_ylabel(f"{a} − {a}_d [{su}]")
        axes[i].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{robot.name}: tracking error")
    fig.tight_layout()
    return fig


def path_figure(robot: RobotModel, logs: Logs) -> Figure:
    """Fig. 5: the desired and the traversed path in the first two task coordinates."""
    unit = robot.task_unit
    k, su = _scale(robot)
    fig = Figure(figsize=(5.5, 4.5))
    ax = fig.subplots()
    first = next(iter(logs.values()))
    a0, a1 = robot.task_axes[:2]
    u0, u1 = axis_unit(a0, unit), axis_unit(a1, unit)
    ax.plot(k * first[f"{a0}_d_{u0}"], k * first[f"{a1}_d_{u1}"], "k--", lw=1.2,
            label="desired")
    for name, log in logs.items():
        xa = log[f"{a0}_true_{u0}"]
        ya = log[f"{a1}_true_{u1}"]
        if not np.all(np.isfinite(xa)):
            xa, ya = log[f"{a0}_{u0}"], log[f"{a1}_{u1}"]
        ax.plot(k * xa, k * ya, lw=0.8, label=name)
        ax.plot(k * xa[:1], k * ya[:1], "*", color="k")
        ax.plot(k * xa[-1:], k * ya[-1:], "+", color="k")
    ax.set_xlabel(f"{a0} [{su}]")
    ax.set_ylabel(f"{a1} [{su}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("desired and traversed path (* start, + end)")
    fig.tight_layout()
    return fig


def efforts_figure(robot: RobotModel, logs: Logs,
                   limits: tuple[float, float] | None = None) -> Figure:
    """Fig. 6: actuator efforts against time, with the saturation ``limits`` (N or N·m)
    dotted where they fall near the data (else named in the title)."""
    eff = "n" if robot.actuator_kind == "cable" else "nm"
    label = "tension [N]" if eff == "n" else "torque [N·m]"
    fig = Figure(figsize=(7, 2.0 * robot.m))
    axes = fig.subplots(robot.m, 1, sharex=True, squeeze=False)[:, 0]
    for name, log in logs.items():
        for i in range(robot.m):
            axes[i].plot(log["t_s"], log[f"u{i + 1}_{eff}"], lw=0.8, label=name)
    cols = [log[f"u{i + 1}_{eff}"] for log in logs.values() for i in range(robot.m)]
    lo_all = min((float(np.min(c)) for c in cols if len(c)), default=0.0)
    hi_all = max((float(np.max(c)) for c in cols if len(c)), default=0.0)
    span = max(hi_all - lo_all, 1e-9)
    shown: list[float] = []
    off: list[float] = []
    for lim in limits or ():
        (shown if lo_all - 0.5 * span <= lim <= hi_all + 0.5 * span else off).append(lim)
    for i in range(robot.m):
        for lim in shown:
            axes[i].axhline(lim, color="r", ls=":", lw=0.8)
        axes[i].set_ylabel(f"u{i + 1} {label}")
        axes[i].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    unit = "N" if eff == "n" else "N·m"
    parts = []
    if shown:
        parts.append("dotted: limit " + ", ".join(f"{v:g}" for v in shown) + f" {unit}")
    if off:
        parts.append("limit " + ", ".join(f"{v:g}" for v in off) + f" {unit} off the scale")
    axes[0].set_title("actuator efforts" + (f" ({'; '.join(parts)})" if parts else ""))
    fig.tight_layout()
    return fig


def estimates_figure(robot: RobotModel, logs: Logs, truth: Mapping[str, float]) -> Figure:
    """Parameter estimates against their true values (``truth``: name -> value, SI).

    Up to six parameters: one panel each. More (ARAS-Diamond: 39): one panel per run of
    estimate / truth for every non-zero parameter.
    """
    names = list(truth)
    units = getattr(robot, "param_units", {})
    if len(names) <= 6:
        fig = Figure(figsize=(7, 1.9 * len(names)))
        axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)
        for j, p in enumerate(names):
            axj = axes[j][0]
            for name, log in logs.items():
                if f"est_{p}" in log:
                    axj.plot(log["t_s"], log[f"est_{p}"], lw=0.9, label=name)
            axj.axhline(truth[p], color="k", ls="--", lw=1.0, label="true")
            axj.set_ylabel(f"{p} [{units[p]}]" if p in units else p)
            axj.grid(alpha=0.3)
        axes[0][0].legend(loc="best", fontsize=8)
        axes[-1][0].set_xlabel("t [s]")
        axes[0][0].set_title("parameter estimates vs truth")
    else:
        fig = Figure(figsize=(7, 3.2 * len(logs)))
        axes = fig.subplots(len(logs), 1, sharex=True, squeeze=False)
        nonzero = [p for p in names if abs(truth[p]) > 0.0]
        for ax_row, (name, log) in zip(axes, logs.items(), strict=True):
            ax = ax_row[0]
            for p in nonzero:
                if f"est_{p}" in log:
                    ax.plot(log["t_s"], log[f"est_{p}"] / truth[p], lw=0.7)
            ax.axhline(1.0, color="k", ls="--", lw=1.0)
            ax.set_ylabel(f"{name}: estimate / true")
            ax.grid(alpha=0.3)
        axes[0][0].set_title(f"{len(nonzero)} estimates / truth "
                             f"({len(names) - len(nonzero)} zero-valued not shown)")
        axes[-1][0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def run_figures(robot: RobotModel, logs: Logs, truth: Mapping[str, float],
                limits: tuple[float, float] | None = None) -> dict[str, Figure]:
    """The four figures of :data:`FIGURES` for one run or several overlaid (``logs``:
    label -> log columns as :func:`hal.runlog.read_log` returns them)."""
    if not logs:
        raise ValueError("no run log to plot")
    return {"error": error_figure(robot, logs), "path": path_figure(robot, logs),
            "efforts": efforts_figure(robot, logs, limits),
            "estimates": estimates_figure(robot, logs, truth)}


def save_figures(figs: Mapping[str, Figure], out: str | Path, fmt: str = "png",
                 dpi: int = 130) -> list[Path]:
    """Write each figure as ``out/<name>.<fmt>``; returns the paths.

    Raises:
        ValueError: ``fmt`` is not one of :data:`FORMATS`.
    """
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r} unknown; allowed: {', '.join(FORMATS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figs.items():
        path = out / f"{name}.{fmt}"
        fig.savefig(path, dpi=dpi, format=fmt)
        paths.append(path)
    return paths


def plot_run(robot: RobotModel, log: Mapping[str, np.ndarray], summary: Mapping[str, Any],
             out: Path, limits: tuple[float, float] | None = None,
             fmt: str = "png") -> list[Path]:
    """Write error, path, efforts and estimates figures of one run into ``out``."""
    return plot_overlay(robot, {summary["controller"]: log}, summary, out, limits, fmt)


def plot_overlay(robot: RobotModel, logs: Logs, summary: Mapping[str, Any], out: Path,
                 limits: tuple[float, float] | None = None, fmt: str = "png") -> list[Path]:
    """The same four figures with one line per run (``paradapt compare``)."""
    return save_figures(run_figures(robot, logs, summary["true_parameters"], limits), out, fmt)


def effort_limits(robot: RobotModel, scenario: Mapping[str, Any]) -> tuple[float, float]:
    """The final saturation of actuator 1 as a run applies it: the scenario's
    ``effort.limit_lo`` / ``limit_hi`` within what the actuator can do."""
    e = scenario.get("effort", {})
    lo = max(float(e.get("limit_lo", robot.effort_min[0])), float(robot.effort_min[0]))
    hi = min(float(e.get("limit_hi", robot.effort_max[0])), float(robot.effort_max[0]))
    return lo, hi


def load_run(run_dir: str | Path) -> tuple[RobotModel, dict[str, dict[str, np.ndarray]],
                                           dict[str, float], tuple[float, float]]:
    """The arguments of :func:`run_figures` from a run directory's files.

    Reads ``scenario.yaml`` (robot, controller, effort limits) and ``log.csv``; the true
    parameters come from ``summary.json`` when the run finished, else from the robot's
    model (a killed run has no summary). A directory of ``paradapt compare`` (no log of
    its own, one sub-directory per controller) gives one overlaid line per controller.

    Raises:
        ValueError: no log.csv or scenario.yaml, or an unreadable one (the message
            names the file).
    """
    from hal.runlog import check_log_file, read_log

    root = Path(run_dir)
    if root.exists() and not root.is_dir():
        raise ValueError(f"{root}: is not a directory (expected a run directory with log.csv "
                         "and scenario.yaml)")
    if not root.is_dir():
        raise ValueError(f"{root}: not a directory (expected a run directory with log.csv "
                         f"and scenario.yaml)")
    if (root / "log.csv").is_file():
        runs = [root]
    else:
        runs = sorted(p for p in root.iterdir() if (p / "log.csv").is_file())
        if not runs:
            raise ValueError(f"{root}: no log.csv here nor in a sub-directory (not a run "
                             f"directory)")
    robot: RobotModel | None = None
    logs: dict[str, dict[str, np.ndarray]] = {}
    truth: dict[str, float] = {}
    limits = (0.0, 0.0)
    for run in runs:
        scn_path = run / "scenario.yaml"
        try:
            scn = load_file(scn_path, "scenario file", MAX_SCENARIO_BYTES)
        except YamlFileError as exc:
            raise ValueError(str(exc)) from None
        if not isinstance(scn, dict) or "robot" not in scn:
            raise ValueError(f"{scn_path}: not a scenario (no robot key)")
        rob = _robot_of_run(str(scn["robot"]), scn_path)
        try:
            check_log_file(run / "log.csv")
        except YamlFileError as exc:
            raise ValueError(str(exc)) from None
        if robot is not None and rob.name != robot.name:
            raise ValueError(f"{run}: robot {rob.name} differs from {robot.name} of the other "
                             f"runs in {root}")
        robot = rob
        try:
            log = read_log(run / "log.csv")
        except (OSError, ValueError) as exc:
            raise ValueError(f"{run / 'log.csv'}: {clip(str(exc))}") from None
        if not len(log.get("t_s", ())):
            raise ValueError(f"{run / 'log.csv'}: no rows to plot")
        summary: dict[str, Any] = {}
        if (run / "summary.json").is_file():
            try:
                summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                summary = {}  # a damaged summary: the model's truth below
        truth = dict(summary.get("true_parameters") or rob.true_parameters().as_dict(rob))
        label = str(summary.get("controller") or scn.get("controller") or run.name)
        logs[label if label not in logs else run.name] = log
        try:
            limits = effort_limits(rob, scn)
        except (AttributeError, TypeError, ValueError) as exc:
            raise ValueError(f"{scn_path}: effort section unreadable ({clip(str(exc))})") from None
    assert robot is not None
    return robot, logs, truth, limits


def _robot_of_run(name: str, scn_path: Path) -> RobotModel:
    """The robot a run's ``scenario.yaml`` names: a registered robot, or a description
    file (as given, else beside the run directory's scenario)."""
    from control.robots import get_robot
    from paradapt.robotfile import RobotFileError, is_robot_file, load_robot

    if not is_robot_file(name):
        return get_robot(name)
    for cand in (Path(name), scn_path.parent / name):
        if cand.is_file():
            try:
                return load_robot(cand)
            except RobotFileError as exc:
                raise ValueError(f"{scn_path}: robot {name}: {exc}") from None
    raise ValueError(f"{scn_path}: robot description {name!r} not found (the run's robot "
                     "file must exist to plot the run)")
