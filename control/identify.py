"""Which dynamic parameters can the data determine? (the paper's Remark 3)

Stacks the dynamic regressor Y_m(x, ẋ, ξ1, ξ2) of any :class:`RobotModel` over random
samples inside its workspace and reports

* the numerical rank of the stack, with the tolerance and the singular values of the
  column-normalised stack (so the gap that decides the rank is visible);
* a set of *base* parameters, chosen greedily in the robot's parameter order (a
  parameter is base when its column is not a combination of the columns before it);
* for every other parameter, how it enters: ``Y_m θ_m = Y_B (θ_B + K θ_D)``, so only the
  combinations ``θ_B,i + Σ_j K_ij θ_D,j`` are identifiable, and a parameter whose column
  is zero has no effect at all.

Pure numpy, no I/O: the caller passes the seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from control.robots.base import RobotModel

#: default relative rank tolerance on the column-normalised stack: singular values below
#: ``RANK_RTOL · σ_max`` count as zero. For ARAS-Diamond the exact dependencies sit below
#: 1e-15 σ_max and the smallest genuine direction near 1e-2 σ_max (200 samples), so any
#: value in between gives the same rank.
RANK_RTOL = 1e-9

#: coefficients of a combination below this (relative to the largest one of its row)
#: are printed as zero: they are rounding residue
COEFF_RTOL = 1e-8


@dataclass(frozen=True)
class Identifiability:
    """Result of :func:`identifiability`.

    Attributes:
        names: the parameter names, in regressor column order.
        rank: numerical rank of the stacked regressor.
        tolerance: the absolute singular-value threshold used (on normalised columns).
        singular_values: all singular values of the column-normalised stack, descending.
        base: names of the base parameters (len == rank), in parameter order.
        no_effect: parameters whose regressor column is zero over every sample.
        combinations: base name -> {dependent name: coefficient} with
            ``identifiable = θ_base + Σ coefficient · θ_dependent``.
        samples: number of (x, ẋ, ξ1, ξ2) samples stacked; rows = samples · n.
        seed: the random seed used.
    """

    names: tuple[str, ...]
    rank: int
    tolerance: float
    singular_values: np.ndarray
    base: tuple[str, ...]
    no_effect: tuple[str, ...]
    combinations: dict[str, dict[str, float]]
    samples: int
    seed: int
    notes: list[str] = field(default_factory=list)

    @property
    def dependent(self) -> tuple[str, ...]:
        """Parameters that appear only inside combinations (neither base nor no-effect)."""
        return tuple(n for n in self.names if n not in self.base and n not in self.no_effect)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "n_params": len(self.names),
            "rank": self.rank,
            "tolerance": self.tolerance,
            "rank_rtol": self.tolerance / float(self.singular_values[0]),
            "singular_values": [float(s) for s in self.singular_values],
            "base": list(self.base),
            "dependent": list(self.dependent),
            "no_effect": list(self.no_effect),
            "combinations": {
                b: {"expression": format_combination(b, c), "terms": c}
                for b, c in self.combinations.items()
            },
            "samples": self.samples,
            "seed": self.seed,
        }

    def format(self) -> str:
        """Human-readable report: rank, gap, base combinations, parameters without effect."""
        sv = self.singular_values
        lines = [
            f"parameters: {len(self.names)}   numerical rank: {self.rank}   "
            f"({self.samples} samples, seed {self.seed})",
            f"tolerance: {self.tolerance:.3g} (singular values of the column-normalised "
            f"stack; sigma_max = {sv[0]:.4g})",
        ]
        if 0 < self.rank < len(sv):
            lines.append(
                f"gap: sigma_{self.rank} = {sv[self.rank - 1]:.3e}, "
                f"sigma_{self.rank + 1} = {sv[self.rank]:.3e}"
            )
        lines.append("singular values: " + " ".join(f"{s:.3e}" for s in sv))
        lines.append(f"identifiable combinations ({self.rank}):")
        for b in self.base:
            lines.append("  " + format_combination(b, self.combinations.get(b, {})))
        if self.no_effect:
            lines.append(
                "no effect on the dynamics (not identifiable): " + ", ".join(self.no_effect)
            )
        lines.extend(f"note: {n}" for n in self.notes)
        return "\n".join(lines)


def format_combination(base: str, terms: dict[str, float]) -> str:
    """``base + c1*name1 - c2*name2`` with 6 significant digits."""
    out = base
    for name, c in terms.items():
        sign = "-" if c < 0 else "+"
        out += f" {sign} {abs(c):.6g}*{name}"
    return out


def sample_regressor(
    robot: RobotModel,
    samples: int,
    rng: np.random.Generator,
    x_low: np.ndarray,
    x_high: np.ndarray,
    velocity_scale: float = 1.0,
    accel_scale: float = 1.0,
) -> np.ndarray:
    """Stack Y_m over ``samples`` random (x, ẋ, ξ1, ξ2): x uniform in the box and inside
    ``robot.workspace_ok``, ẋ and ξ2 normal with std ``velocity_scale`` (task units/s),
    ξ1 normal with std ``accel_scale`` (task units/s²). Shape (samples · n, c).

    Raises:
        ValueError: fewer than one in twenty box samples lie in the workspace.
    """
    rows: list[np.ndarray] = []
    tries = 0
    while len(rows) < samples:
        tries += 1
        if tries > 20 * samples + 100:
            raise ValueError(
                f"only {len(rows)} of {tries} poses drawn from the box "
                f"[{x_low.tolist()}, {x_high.tolist()}] are inside the {robot.name} workspace"
            )
        x = rng.uniform(x_low, x_high)
        if not robot.workspace_ok(x):
            continue
        xd, xi2 = rng.normal(0.0, velocity_scale, size=(2, robot.n))
        xi1 = rng.normal(0.0, accel_scale, size=robot.n)
        rows.append(robot.dyn_regressor(x, xd, xi1, xi2))
    return np.concatenate(rows, axis=0)


def identifiability(
    robot: RobotModel,
    *,
    samples: int = 200,
    seed: int = 0,
    x_low: np.ndarray | None = None,
    x_high: np.ndarray | None = None,
    velocity_scale: float = 1.0,
    accel_scale: float = 1.0,
    rank_rtol: float = RANK_RTOL,
) -> Identifiability:
    """Numerical rank and identifiable combinations of ``robot``'s dynamic parameters.

    Args:
        robot: any :class:`RobotModel`.
        samples: number of random (x, ẋ, ξ1, ξ2) samples; samples · n must be ≥ the
            number of parameters.
        seed: seed of the random generator (the result is reproducible).
        x_low, x_high: box the poses are drawn from (task units); default the robot's
            ``sample_box`` attribute.
        velocity_scale, accel_scale: standard deviations of ẋ, ξ2 and of ξ1.
        rank_rtol: relative singular-value tolerance (see :data:`RANK_RTOL`).
    Raises:
        ValueError: too few samples, a bad box or tolerance, or no box given for a robot
            without ``sample_box``.
    """
    p = len(robot.dyn_names)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer):
        raise ValueError(f"samples must be an integer; got {samples!r}")
    if samples * robot.n < p:
        need = -(-p // robot.n)
        raise ValueError(
            f"samples = {samples} gives {samples * robot.n} regressor rows for {p} parameters; "
            f"need samples >= {need}"
        )
    if not 0.0 < rank_rtol < 1.0:
        raise ValueError(f"rank_rtol = {rank_rtol} must be in (0, 1)")
    if x_low is None or x_high is None:
        box = getattr(robot, "sample_box", None)
        if box is None:
            raise ValueError(
                f"robot {robot.name!r} has no sample_box; pass x_low and x_high (task units)"
            )
        x_low = box[0] if x_low is None else x_low
        x_high = box[1] if x_high is None else x_high
    lo = np.asarray(x_low, dtype=float)
    hi = np.asarray(x_high, dtype=float)
    if lo.shape != (robot.n,) or hi.shape != (robot.n,) or not np.all(lo < hi):
        raise ValueError(
            f"the sample box needs x_low < x_high, each of shape ({robot.n},); "
            f"got {lo.tolist()}, {hi.tolist()}"
        )
    rng = np.random.default_rng(seed)
    w = sample_regressor(robot, samples, rng, lo, hi, velocity_scale, accel_scale)
    return analyse(w, tuple(robot.dyn_names), rank_rtol=rank_rtol, samples=samples, seed=seed)


def analyse(
    w: np.ndarray,
    names: tuple[str, ...],
    *,
    rank_rtol: float = RANK_RTOL,
    samples: int = 0,
    seed: int = 0,
) -> Identifiability:
    """Rank, base parameters and combinations of a stacked regressor ``w`` (rows, c)."""
    w = np.asarray(w, dtype=float)
    if w.ndim != 2 or w.shape[1] != len(names):
        raise ValueError(f"w must have shape (rows, {len(names)}); got {w.shape}")
    norms = np.linalg.norm(w, axis=0)
    top = float(norms.max()) if norms.size else 0.0
    if top == 0.0:
        raise ValueError("the stacked regressor is zero: no parameter has any effect")
    zero = norms <= 1e-12 * top
    wn = np.where(zero, 0.0, w / np.where(zero, 1.0, norms))
    sv = np.linalg.svd(wn, compute_uv=False)
    tol = rank_rtol * float(sv[0])
    rank = int(np.sum(sv > tol))

    # greedy base selection in parameter order (Gram-Schmidt with re-orthogonalisation);
    # a residual below the tolerance means "combination of the earlier base columns"
    basis = np.zeros((w.shape[0], 0))
    base_idx: list[int] = []
    for j in range(len(names)):
        if zero[j]:
            continue
        r = wn[:, j].copy()
        for _ in range(2):
            r -= basis @ (basis.T @ r)
        if np.linalg.norm(r) > np.sqrt(rank_rtol):
            base_idx.append(j)
            basis = np.column_stack((basis, r / np.linalg.norm(r)))
    notes = []
    if len(base_idx) != rank:
        notes.append(
            f"greedy base selection found {len(base_idx)} independent columns, SVD rank {rank}"
        )
    dep_idx = [j for j in range(len(names)) if not zero[j] and j not in base_idx]
    combos: dict[str, dict[str, float]] = {names[b]: {} for b in base_idx}
    if dep_idx:
        wb = wn[:, base_idx]
        k_norm, *_ = np.linalg.lstsq(wb, wn[:, dep_idx], rcond=None)
        # back to physical units: w_D = w_B K  with K_ij = K̃_ij n_Dj / n_Bi
        k = k_norm * norms[dep_idx][None, :] / norms[base_idx][:, None]
        for i, b in enumerate(base_idx):
            row = k[i]
            big = np.max(np.abs(row))
            for jj, d in enumerate(dep_idx):
                if big > 0 and abs(row[jj]) > COEFF_RTOL * max(big, 1.0):
                    combos[names[b]][names[d]] = float(row[jj])
    return Identifiability(
        names=names,
        rank=rank,
        tolerance=tol,
        singular_values=sv,
        base=tuple(names[j] for j in base_idx),
        no_effect=tuple(n for n, z in zip(names, zero, strict=True) if z),
        combinations=combos,
        samples=samples,
        seed=seed,
        notes=notes,
    )
