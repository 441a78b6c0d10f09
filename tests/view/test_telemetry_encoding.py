"""The writer process's text templates give the bytes of the message dictionaries."""

from __future__ import annotations

import random

import pytest

from hal.loop import log_columns
from paradapt.experiment import build
from paradapt.scenario import load_scenario
from paradapt.telemetry import encode_json, layout_for


@pytest.mark.parametrize(("robot", "timing"), [("kamal", False), ("kamal", True),
                                               ("diamond", False)])
@pytest.mark.parametrize("truth", [True, False])
def test_encoded_messages_are_the_encoded_dictionaries(robot: str, timing: bool,
                                                       truth: bool) -> None:
    b = build(load_scenario(robot, duration_s=1.0))
    cols = log_columns(b.robot, b.law, timing=timing)
    lay = layout_for(b, cols, truth)
    rng = random.Random(1)
    for k in range(200):
        row = [rng.uniform(-3.0, 3.0) * 10.0 ** rng.randint(-9, 3) for _ in cols]
        if k % 7 == 0:
            row[rng.randrange(len(row))] = float("nan")
        if k % 11 == 0:
            row[rng.randrange(len(row))] = -float("inf")
        row[cols.index("saturated")] = float(k % 2)
        row[cols.index("feasible")] = float(k % 3 != 0)
        ns = 1_700_000_000_123_456_789 + 1_000_000 * k
        want = [(t, encode_json(m)) for t, m in lay.messages(row, k % 5 == 0, ns)]
        assert lay.encode_messages(row, k % 5 == 0, ns) == want
