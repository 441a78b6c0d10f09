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
    axes[0].legend(loc="upper right", fontsize=8)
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
    for i in range(robot.m):
        if limits is not None:
            for lim in limits:
                axes[i].axhline(lim, color="r", ls=":", lw=0.8)
        axes[i].set_ylabel(f"u{i + 1} {label}")
        axes[i].grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("actuator efforts (dotted: limits)")
    paths.append(_save(fig, out / "efforts.png"))

    names = list(summary["true_parameters"])
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True,
                             squeeze=False)
    for j, p in enumerate(names):
        axj = axes[j][0]
        for name, log in logs.items():
            if f"est_{p}" in log:
                axj.plot(log["t_s"], log[f"est_{p}"], lw=0.9, label=name)
        axj.axhline(summary["true_parameters"][p], color="k", ls="--", lw=1.0, label="true")
        axj.set_ylabel(p)
        axj.grid(alpha=0.3)
    axes[0][0].legend(loc="upper right", fontsize=8)
    axes[-1][0].set_xlabel("t [s]")
    axes[0][0].set_title("parameter estimates vs truth")
    paths.append(_save(fig, out / "estimates.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
