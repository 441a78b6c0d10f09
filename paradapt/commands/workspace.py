"""``paradapt workspace ROBOT.yaml``: the wrench-feasible workspace of a described robot.

On a grid over the task space (planar: x, y at the home angle — and, with
``--orientation-deg``, at home ± that angle, a point counting only when feasible at
all; spatial: x, y slices at several heights, the orientation at home and, with
``--orientation-deg``, ± that angle about each axis) a pose is feasible when the
platform can be held at rest, and accelerated by ±``--acc-margin`` on every task axis,
against gravity and the ``--wrench`` with every tension in the cables' limits
(:mod:`control.workspace`, true = nominal geometry). Writes ``workspace.png`` (planar: a
map; spatial: one map per slice; the grid spans the frame, the described workspace box
dashed) and ``workspace.csv`` (one row per grid point).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from paradapt.cli import EXIT_OK, ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("workspace", help="wrench-feasible workspace of a robot description "
                       "(PNG map or slices + CSV)", description=__doc__)
    p.add_argument("robot_file", metavar="ROBOT.yaml", help="robot description file")
    p.add_argument("--step", type=float, default=None, metavar="M",
                   help="grid step, m (default: 1/40 of the workspace box's largest side)")
    p.add_argument("--slices", type=int, default=5, help="spatial: number of z slices (default 5)")
    p.add_argument("--wrench", metavar="W1,...,Wn", default=None,
                   help="external generalised force on the platform, N / N·m per task axis")
    p.add_argument("--acc-margin", type=float, default=0.0, metavar="M_S2",
                   help="acceleration margin on every task axis, m/s² or rad/s² (default 0)")
    p.add_argument("--orientation-deg", type=float, default=0.0, metavar="DEG",
                   help="also require feasibility at home orientation ± DEG (default 0)")
    p.add_argument("--out", metavar="DIR", default="workspace", help="output directory")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from control.workspace import grid_feasible
    from paradapt.robotfile import RobotFileError, load_robot

    try:
        robot = load_robot(args.robot_file)
    except RobotFileError as exc:
        raise ConfigError(str(exc)) from None
    n = robot.n
    w_ext = np.zeros(n)
    if args.wrench:
        try:
            vals = [float(v) for v in args.wrench.split(",")]
        except ValueError:
            raise ConfigError(f"--wrench {args.wrench!r}: expected {n} comma-separated numbers "
                              "(N, N·m)") from None
        if len(vals) != n or not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"--wrench has {len(vals)} entries; {robot.name} needs {n} finite "
                              f"values ({', '.join(robot.task_axes)})")
        w_ext = np.asarray(vals)
    if not (math.isfinite(args.acc_margin) and 0 <= args.acc_margin <= 100):
        raise ConfigError(f"--acc-margin {args.acc_margin} out of range: allowed [0, 100] m/s²")
    if not 0 <= args.orientation_deg <= 90:
        raise ConfigError(f"--orientation-deg {args.orientation_deg} out of range: allowed [0, 90]")
    if not 1 <= args.slices <= 50:
        raise ConfigError(f"--slices {args.slices} out of range: allowed [1, 50]")
    # the grid spans the frame (the anchors' bounding box, inset 2 %) on the position axes
    anchors = robot.anchors(robot.true_parameters().kin)
    lo = anchors.min(axis=0)
    hi = anchors.max(axis=0)
    inset = 0.02 * (hi - lo)
    lo, hi = lo + inset, hi - inset
    side = float(np.max(hi[:2] - lo[:2]))
    step = args.step if args.step is not None else side / 40
    if not (math.isfinite(step) and side / 400 <= step <= side):
        raise ConfigError(f"--step {step} out of range: allowed [{side / 400:.4g}, {side:.4g}] m")
    params = robot.true_parameters()
    ulo, uhi = robot.effort_min, robot.effort_max
    xs = np.arange(lo[0], hi[0] + 1e-9, step)
    ys = np.arange(lo[1], hi[1] + 1e-9, step)
    rot_n = {2: 0, 3: 1, 6: 3}[n]
    orient = []
    if args.orientation_deg and rot_n:
        a = math.radians(args.orientation_deg)
        for i in range(rot_n):
            for s in (-a, a):
                o = np.zeros(rot_n)
                o[i] = s
                orient.append(o)
    zs = [None] if n < 6 else list(np.linspace(lo[2], hi[2], args.slices))
    out = Path(args.out)
    from paradapt.inputs import InputError, check_output_dir

    try:
        check_output_dir(out, "--out")
    except InputError as exc:
        raise ConfigError(str(exc)) from None
    maps = []
    rows = []
    for z in zs:
        fixed = robot.home.copy()
        if z is not None:
            fixed[2] = z
        feas = grid_feasible(robot, [xs, ys], fixed, [0, 1], params, ulo, uhi, w_ext,
                             args.acc_margin, orient)
        maps.append(feas)
        for i, x in enumerate(xs):
            for j, y in enumerate(ys):
                rows.append((x, y, fixed[2] if z is not None else math.nan, int(feas[i, j])))
    try:  # made only now: every check and the computation are done
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {str(out)!r}: cannot create ({exc.strerror})") from None
    with (out / "workspace.csv").open("w") as fh:
        fh.write("x_m,y_m,z_m,feasible\n")
        for r in rows:
            fh.write(f"{r[0]:.6g},{r[1]:.6g},{r[2]:.6g},{r[3]}\n")
    k = len(maps)
    fig, axes = plt.subplots(1, k, figsize=(max(6.0, 4.2 * k), 4.8), squeeze=False)
    box_lo, box_hi = robot.desc.workspace_lo, robot.desc.workspace_hi
    for ax, feas, z in zip(axes[0], maps, zs, strict=True):
        ax.imshow(feas.T, origin="lower", extent=(xs[0], xs[-1], ys[0], ys[-1]), cmap="Greens",
                  vmin=0, vmax=1.5, aspect="equal")
        ax.plot(anchors[:, 0], anchors[:, 1], "k^", ms=5)
        ax.plot([robot.home[0]], [robot.home[1]], "r+", ms=10)
        ax.add_patch(plt.Rectangle((box_lo[0], box_lo[1]), box_hi[0] - box_lo[0],
                                   box_hi[1] - box_lo[1], fill=False, ls="--", color="b"))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        frac = float(np.mean(feas))
        ax.set_title(f"z = {z:.2f} m: {100 * frac:.0f} % feasible" if z is not None
                     else f"{100 * frac:.0f} % feasible")
    fig.suptitle(f"{robot.name}: wrench-feasible workspace (green), tensions in limits")
    fig.tight_layout()
    fig.savefig(out / "workspace.png", dpi=90)
    plt.close(fig)
    total = float(np.mean([np.mean(m) for m in maps]))
    summary = {"robot": robot.name, "points": len(rows), "feasible_fraction": total,
               "step_m": step, "wrench": w_ext.tolist(), "acc_margin": args.acc_margin,
               "orientation_deg": args.orientation_deg}
    (out / "workspace.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"workspace: {robot.name}, {len(rows)} grid points, {100 * total:.1f} % feasible; "
          f"{out / 'workspace.png'}, {out / 'workspace.csv'}")
    return EXIT_OK
