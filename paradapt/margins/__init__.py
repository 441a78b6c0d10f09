"""Robustness margins: the largest magnitude of each plant effect at which each law tracks.

For every effect named in a margins spec (a group of scenario keys: the drive train's
Coulomb friction, the cables' compliance, the robot-as-built deviation, ...) and every
law, the search finds the largest multiple of the effect's **lab value** (its value in the
lab preset, ``paradapt/scenarios/kamal_lab.yaml``) at which the law keeps the steady-state
RMS error at or below ``steady_rms_limit`` on every task axis, with no fault, on every
seed. Each run is an ordinary ``paradapt run`` through the sweep engine
(:mod:`paradapt.sweep`): the same records, the same resumption (``points/<hash>.json``),
local processes or Ray.

A margins spec (YAML)::

    base:
      robot: kamal                  # or scenario: FILE; the scenario every effect is added to
      set: {duration_s: 10.0}       # fixed overrides (dotted keys, as --set)
    lab: ../scenarios/kamal_lab.yaml    # where the effects' lab values are read
    laws:                           # a list (every plant engine) or engine -> list
      paradapt: [theorem1, nominal, pd]
      mujoco: [theorem1]
    seeds: 10                       # seeds 0..9, or a list of seeds
    multiples: [0.01, 0.03, 0.1, 0.3, 1, 3, 10, 30, 100]   # the grid, x the lab value
    search: bisect                  # bisect | step
    steady_rms_limit: 1.0e-3        # m (rad on an orientation axis), per task axis
    effects:
      drive_coulomb:
        label: drive-train Coulomb friction
        scale: [plant.drive_coulomb]           # keys set to lab value x multiple
      cable_elasticity:
        inverse: [plant.cable_ea_n]            # keys set to lab value / multiple
        with: [plant.cable_damping_s, plant.cable_extra_length_m]   # at their lab values
      payload:
        scale: [plant.payload.mass_kg]
        set: {plant.payload.t_s: 5.0}          # fixed values (any scenario key)
        multiples: [0.3, 1, 3, 10]             # this effect's own grid

**The monotonicity assumption.** The search assumes that a law that passes at a multiple
passes at every smaller one, and that one that fails at a multiple fails at every larger
one (an effect that helps at some magnitude would break it: the margin found is then
the edge of the first failing region the search met, which is still a magnitude that
fails). Under it:

* a **level** (one multiple) passes when every seed passes, and fails at its first failing
  seed: the seeds are run in order and the level stops there (with several workers a few
  later seeds may already be running; they are spent, not counted against the level);
* ``search: step`` tests the multiples upwards and stops at the first failing one;
  ``search: bisect`` bisects the grid (the first level tested is the middle one) and stops
  when the largest passing multiple and the smallest failing one are neighbours: about
  log2(levels + 1) levels instead of up to all of them;
* the **margin** is the largest passing multiple; ``< lowest`` when the lowest fails,
  ``>= highest`` when the highest passes.

A law's **baseline** (every effect off: the base scenario) is run first on every seed; a
law that fails it has no margin to measure ("fails without the effect") and its searches
are skipped. An effect the plant engine does not model (MuJoCo refuses the plant effects
it lacks) is reported ``not modelled``: its searches on that engine are skipped.

Outputs, under ``--out``: ``margins.json`` (every search, level and verdict), ``levels.csv``
(one row per tested level), ``margins.md`` (the law x effect table), ``margins.png`` (the
plot), and the sweep engine's ``points/`` and ``runs/``. Rerunning the same spec into the
same directory replays the finished runs from ``points/`` and runs only what is missing.

The package by role: :mod:`~paradapt.margins.spec` (the spec and its effects),
:mod:`~paradapt.margins.search` (the levels and their early stops),
:mod:`~paradapt.margins.runs` (trials as sweep points and the driver),
:mod:`~paradapt.margins.report` (the table, the levels, the plot). The names below import
from the package as they did from its modules.
"""

from paradapt.margins.report import (  # noqa: F401 - the package's names
    levels_markdown,
    levels_rows,
    margin_cell,
    plot_margins,
    stderr_progress,
    table_markdown,
    write_outputs,
)
from paradapt.margins.runs import (  # noqa: F401
    MarginsResult,
    SearchResult,
    SweepRunner,
    outcome_of,
    run_margins,
    trial_point,
)
from paradapt.margins.search import Level, LevelSearch, Outcome, Trial, run_search  # noqa: F401
from paradapt.margins.spec import (  # noqa: F401
    BASELINE,
    DEFAULT_MULTIPLES,
    SEARCHES,
    Effect,
    MarginSpec,
    MarginSpecError,
    load_spec,
    parse_spec,
)
