"""PNG plots of a run, like the paper's Figs. 4–6 (matplotlib, Agg backend, no display)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from control.robots.base import RobotModel  # noqa: E402


def _scale(robot: RobotModel) -> tuple[float, str]:
    return (1e3, "mm") if robot.task_unit == "m" else (180.0 / np.pi, "deg")


def plot_run(robot: RobotModel, log: dict[str, np.ndarray], summary: dict[str, Any],
             out: Path, limits: tuple[float, float] | None = None) -> list[Path]:
    """Write error.png, path.png, efforts.png and estimates.png into ``out``."""
    return plot_overlay(robot, {summary["controller"]: log}, summary, out, limits)


def plot_overlay(robot: RobotModel, logs: dict[str, dict[str, np.ndarray]],
                 summary: dict[str, Any], out: Path,
                 limits: tuple[float, float] | None = None) -> list[Path]:
    """The same four figures with one line per controller (``paradapt compare``)."""
    out.mkdir(parents=True, exist_ok=True)
    unit = robot.task_unit
    k, su = _scale(robot)
    ax_names = robot.task_axes
    paths: list[Path] = []

    fig, axes = plt.subplots(robot.n, 1, figsize=(7, 2.4 * robot.n), sharex=True)
    for name, log in logs.items():
        for i, a in enumerate(ax_names):
            err = log[f"{a}_true_{unit}"] - log[f"{a}_d_{unit}"]
            if not np.all(np.isfinite(err)):
                err = log[f"e_{a}_{unit}"]
            axes[i].plot(log["t_s"], k * err, lw=0.8, label=name)
    for i, a in enumerate(ax_names):
        axes[i].set_ylabel(f"{a} − {a}_d [{su}]")
        axes[i].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{robot.name}: tracking error")
    paths.append(_save(fig, out / "error.png"))

    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    first = next(iter(logs.values()))
    a0, a1 = ax_names[:2]
    ax.plot(k * first[f"{a0}_d_{unit}"], k * first[f"{a1}_d_{unit}"], "k--", lw=1.2,
            label="desired")
    for name, log in logs.items():
        xa = log[f"{a0}_true_{unit}"]
        ya = log[f"{a1}_true_{unit}"]
        if not np.all(np.isfinite(xa)):
            xa, ya = log[f"{a0}_{unit}"], log[f"{a1}_{unit}"]
        ax.plot(k * xa, k * ya, lw=0.8, label=name)
        ax.plot(k * xa[:1], k * ya[:1], "*", color="k")
        ax.plot(k * xa[-1:], k * ya[-1:], "+", color="k")
    ax.set_xlabel(f"{a0} [{su}]")
    ax.set_ylabel(f"{a1} [{su}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("desired and traversed path (* start, + end)")
    paths.append(_save(fig, out / "path.png"))

    eff = "n" if robot.actuator_kind == "cable" else "nm"
    label = "tension [N]" if eff == "n" else "torque [N·m]"
    fig, axes = plt.subplots(robot.m, 1, figsize=(7, 2.0 * robot.m), sharex=True)
    for name, log in logs.items():
        for i in range(robot.m):
            axes[i].plot(log["t_s"], log[f"u{i + 1}_{eff}"], lw=0.8, label=name)
    lo_all = min(float(np.min(log[f"u{i + 1}_{eff}"])) for log in logs.values()
                 for i in range(robot.m))
    hi_all = max(float(np.max(log[f"u{i + 1}_{eff}"])) for log in logs.values()
                 for i in range(robot.m))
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
    paths.append(_save(fig, out / "efforts.png"))

    truth = summary["true_parameters"]
    names = list(truth)
    units = getattr(robot, "param_units", {})
    if len(names) <= 6:
        fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True,
                                 squeeze=False)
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
        # many parameters (ARAS-Diamond: 39): one panel of estimate / truth per parameter
        fig, axes = plt.subplots(len(logs), 1, figsize=(7, 3.2 * len(logs)), sharex=True,
                                 squeeze=False)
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
    paths.append(_save(fig, out / "estimates.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
