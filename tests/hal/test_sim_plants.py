"""Every simulated bus backend drives the same plant: the robot as built (its drawn
deviation from the description the controller is told), integrated by the scenario's
engine with the scenario's plant effects — never the nominal model, whichever drives the
lab's file names."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.hal._hw import built, run_hw

OPTS: dict[str, dict[str, Any]] = {
    "can": {"interface": "virtual", "lockstep": True},
    "cia402": {"interface": "virtual", "lockstep": True},
    "odrive": {"interface": "virtual", "lockstep": True},
}


@pytest.mark.parametrize("backend", sorted(OPTS))
def test_the_simulated_drives_move_the_robot_as_built(tmp_path: Path, backend: str) -> None:
    over = ["plant.drive_coulomb=0.5", "plant.drive_viscous=1.0"]
    b = built(backend, 0.2, over)
    nominal = b.robot.nominal_parameters()
    assert not np.allclose(np.asarray(b.plant_params.kin), np.asarray(nominal.kin))
    s, _, rig, _ = run_hw(tmp_path, backend, OPTS[backend], duration_s=0.2, overrides=over)
    assert s["faults"] == []
    plant_info = json.loads((tmp_path / "run.json").read_text())["plant"]
    assert plant_info["kind"] == "EffectsPlant"
    assert plant_info["effects"]["drive_coulomb"] == pytest.approx(0.5)
    world = rig.info.get("world")
    plant = getattr(world, "plant", None) or rig.info["plant"]
    plant = getattr(plant, "plant", plant)  # a RecordingPlant wraps it
    np.testing.assert_allclose(np.asarray(plant.params.kin), np.asarray(b.plant_params.kin))
    np.testing.assert_allclose(np.asarray(plant.params.dyn), np.asarray(b.plant_params.dyn))
