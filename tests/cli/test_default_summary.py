"""The default run's results are pinned: the speed work on the lockstep path
must leave them as they were.

The reference is the summary of ``paradapt run`` (default 20 s Kamal-ol-molk scenario,
seed 0) before that work. Its error metrics and efforts were computed from log.csv (9
significant digits: 1e-8 m above 1 m); the summary now comes from the logged rows at
full precision, so those agree to the CSV's resolution, and the estimates (which never
went through the CSV) to rounding.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from paradapt.cli import main

BEFORE = {
    "rms_error": [5.7136257006359536e-05, 0.00016392997593148043],
    "steady_rms_error": [5.519803449314272e-05, 8.26224262961376e-05],
    "max_error": [0.0001917999999998532, 0.0008672020000000114],
    "steady_max_error": [0.00017821000000006748, 0.00022378599999994808],
    "itae": [0.009176824603271948, 0.015010427453094027],
    "tension_min_n": [7.8633691, 8.47618568, 7.53699848],
    "tension_max_n": [11.2781869, 11.3608291, 9.94340009],
}
ESTIMATES = {"c": 2.1604682287577925, "d": 1.8036488887933393, "m": 0.26043867510701757}
#: the scenario those results came from: the simulated robot *is* its description (no
#: deviation, exact home lengths), the estimates 10 % off, Γ = 1 — since then the default
#: is the robot as built (docs/simulation/robot-as-built.md); this pins the same path
AS_DRAWN = ["--set", "as_built.mode=none", "--set", "sensors.home_lengths=exact",
            "--set", "initial_error.c=0.1", "--set", "initial_error.d=-0.1",
            "--set", "initial_error.m=0.1", "--set", "gain_presets.default.theorem1.Gamma=[1.0]"]


def test_the_default_run_gives_the_results_it_gave_before(tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["run", "--quiet", "--no-plots", "--no-mcap", "--out", str(out), *AS_DRAWN]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == 20.0 and s["faults"] == [] and s["saturations"] == 0
    for key in ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae"):
        np.testing.assert_allclose(s[key], BEFORE[key], rtol=0, atol=1e-8, err_msg=key)  # m
    for key in ("tension_min_n", "tension_max_n"):  # N: the CSV's 9 digits
        np.testing.assert_allclose(s[key], BEFORE[key], rtol=5e-9, atol=0, err_msg=key)
    assert list(s["estimates"]) == list(ESTIMATES)
    np.testing.assert_allclose(list(s["estimates"].values()), list(ESTIMATES.values()),
                               rtol=1e-12, atol=0)
