"""The plant's effects (sim_backend/effects.py, docs/simulation/plant-effects.md): each one
does what its key says, in its units; all off is today's rigid plant."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from control.robots.kamal import KamalOlMolk
from paradapt.experiment import build, holding_efforts
from paradapt.scenario import ScenarioError, load_scenario
from sim_backend.effects import EffectsPlant, PlantEffects, auto_substep, make_plant
from sim_backend.plant import Plant
from sim_backend.sensors import CameraModel

LAB = Path(__file__).resolve().parents[2] / "paradapt" / "scenarios" / "kamal_lab.yaml"
_B = build(load_scenario(overrides=["as_built.mode=none", "sensors.home_lengths=exact"]))
#: the default scenario's homing pose, m
HOME = [float(v) for v in _B.x_home]


def _held() -> tuple[KamalOlMolk, list[float]]:
    """The Kamal-ol-molk as described and the tensions that hold it at rest at HOME."""
    return _B.robot, holding_efforts(_B)  # type: ignore[return-value]


def _run(plant: Plant, u: list[float], seconds: float) -> np.ndarray:
    xs = []
    for _ in range(int(round(seconds * 1000))):
        plant.set_efforts(u)
        plant.advance(1e-3)
        xs.append(plant.x)
    return np.asarray(xs)


def test_all_effects_off_is_the_rigid_plant() -> None:
    r = KamalOlMolk()
    p = make_plant(r, r.true_parameters(), HOME, 5e-4, PlantEffects())
    assert type(p) is Plant
    assert make_plant(r, r.true_parameters(), HOME, 5e-4, None).__class__ is Plant


def test_the_plant_starts_in_equilibrium_with_its_initial_efforts() -> None:
    r, u0 = _held()
    eff = PlantEffects(cable_ea_n=2e4, cable_damping_s=2e-4, cable_extra_length_m=0.3,
                       drum_inertia_kgm2=1e-3)
    p = make_plant(r, r.true_parameters(), HOME, 5e-4, eff, u0)
    xs = _run(p, u0, 1.0)
    assert np.max(np.abs(xs - HOME)) < 5e-6  # m: at rest, cables pre-stretched by u0


def test_torque_lag_reaches_63_percent_after_one_time_constant_and_is_quantised() -> None:
    r, u0 = _held()
    eff = PlantEffects(torque_bandwidth_hz=50.0, torque_step=0.08)
    p = make_plant(r, r.true_parameters(), HOME, 5e-4, eff, u0)
    step = [u + 1.0 for u in u0]
    p.set_efforts(step)
    tau = 1.0 / (2 * math.pi * 50.0)
    n = int(round(tau / 1e-3))
    for _ in range(n):
        p.advance(1e-3)
    frac = (np.asarray(p.efforts) - u0) / 1.0
    expected = 1 - math.exp(-n * 1e-3 / tau)
    q = np.round(np.asarray(step) / 0.08) * 0.08  # the drive applies a multiple of 0.08 N
    np.testing.assert_allclose(np.asarray(p.efforts),
                               np.asarray(u0) + (q - np.asarray(u0)) * expected, atol=1e-9)
    assert np.all(frac > 0.5)


def test_drum_coulomb_friction_holds_a_small_imbalance_that_moves_the_rigid_plant() -> None:
    r, u0 = _held()
    push = [u0[0] + 0.3, u0[1], u0[2]]  # 0.3 N more on actuator 1
    free = _run(make_plant(r, r.true_parameters(), HOME, 5e-4, PlantEffects(), u0), push, 0.2)
    held = _run(make_plant(r, r.true_parameters(), HOME, 5e-4,
                           PlantEffects(drive_coulomb=1.0, friction_velocity=1e-4), u0),
                push, 0.2)
    moved_free = float(np.max(np.abs(free[-1] - HOME)))
    moved_held = float(np.max(np.abs(held[-1] - HOME)))
    assert moved_free > 5e-3  # m: free, it accelerates away
    assert moved_held < 1e-4 * 0.2 * 10  # creeps at most ~ the smoothing velocity
    assert moved_held < moved_free / 100


def test_elastic_cables_stretch_by_tension_over_stiffness_and_the_encoders_read_the_drum() -> None:
    r, u0 = _held()
    ea, extra = 2e4, 0.3
    p = make_plant(r, r.true_parameters(), HOME, 5e-4,
                   PlantEffects(cable_ea_n=ea, drum_inertia_kgm2=1e-3, cable_extra_length_m=extra),
                   u0)
    assert isinstance(p, EffectsPlant)
    q_geo = np.asarray(p.actuator_tuple_geometric())
    q_enc = np.asarray(p.actuator_tuple())
    stretch = q_geo - q_enc
    np.testing.assert_allclose(stretch, np.asarray(u0) * (q_enc + extra) / ea, rtol=1e-9)


def test_the_substep_follows_the_stiffest_cable() -> None:
    r = KamalOlMolk()
    soft = auto_substep(r, r.true_parameters(), HOME, PlantEffects(cable_ea_n=2e3), 5e-4)
    stiff = auto_substep(r, r.true_parameters(), HOME, PlantEffects(cable_ea_n=2e6), 5e-4)
    assert soft == 5e-4  # the requested step is fine enough
    assert stiff < 5e-5  # 0.2/omega of a 2 MN cable on 0.25 kg
    r2, u0 = _held()
    p = make_plant(r2, r2.true_parameters(), HOME, 5e-4,
                   PlantEffects(cable_ea_n=2e6, drum_inertia_kgm2=1e-3), u0)
    xs = _run(p, u0, 0.2)
    assert np.all(np.isfinite(xs)) and np.max(np.abs(xs - HOME)) < 1e-5


def test_an_external_step_wrench_accelerates_the_platform_by_f_over_m() -> None:
    r, u0 = _held()
    f = 0.05  # N along x
    p = make_plant(r, r.true_parameters(), HOME, 5e-4,
                   PlantEffects(wrench_step=(f, 0.0)), u0)
    xs = _run(p, u0, 0.02)  # short: the held tensions' restoring stiffness stays small
    np.testing.assert_allclose(xs[-1][0] - HOME[0], 0.5 * f / 0.25 * 0.02 ** 2, rtol=0.03)


def test_a_payload_change_makes_the_platform_heavier_at_its_time() -> None:
    r, u0 = _held()
    p = make_plant(r, r.true_parameters(), HOME, 5e-4,
                   PlantEffects(payload_t_s=0.05, payload_kg=0.05), u0)
    xs = _run(p, u0, 0.1)
    assert p.params.dyn[0] == pytest.approx(0.30)
    assert xs[40][1] == pytest.approx(HOME[1], abs=1e-9)  # before: held
    assert xs[-1][1] < HOME[1] - 1e-4  # after: the held tensions no longer carry it


def test_camera_latency_jitter_delays_each_frame_in_order() -> None:
    cam = CameraModel(rate_hz=100.0, noise_m=0.0, latency_s=0.01, latency_jitter_s=0.005,
                      jitter_rng=np.random.default_rng(3))
    got = []
    for k in range(2000):
        t = k * 1e-4
        while cam.due(t):
            cam.capture(t, (0.0, 0.0))
        frame = cam.deliver(t)
        if frame is not None:
            got.append((t, frame[0], frame[1]))
    lat = np.array([t - tc for t, tc, _ in got])
    seqs = [s for _, _, s in got]
    assert seqs == sorted(seqs) and len(got) > 10
    assert lat.min() >= 0.01 - 1e-9 and lat.max() <= 0.015 + 1e-4 + 1e-9
    assert lat.max() - lat.min() > 0.002  # jitter, not a fixed delay


@pytest.mark.parametrize(("sets", "needle"), [
    (["plant.cable_ea_n=-1"], "plant.cable_ea_n=-1 out of range: allowed [0, 1e+09] N"),
    (["plant.drum_inertia_kgm2=1e-3"], "needs elastic cables"),
    (["plant.wrench.step=[1, 2, 3]"], "plant.wrench.step has 3 entries; the robot has 2"),
    (["plant.payload.colour=1"], "unknown scenario key 'plant.payload.colour'"),
    (["plant.cable_stiffness=1"], "unknown scenario key 'plant.cable_stiffness'"),
    (["sensors.camera_latency_jitter_s=0.5"], "camera_latency_jitter_s=0.5 out of range"),
])
def test_bad_plant_settings_are_refused(sets: list[str], needle: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        from paradapt.experiment import plant_effects

        plant_effects(build(load_scenario(overrides=sets)))
    assert needle in str(exc.value)


def test_cable_effects_are_refused_on_the_diamond() -> None:
    scn = load_scenario(robot="diamond")  # (its file lists only the joints' keys)
    scn.plant["cable_ea_n"] = 1e4
    with pytest.raises(ScenarioError, match="are for cable robots"):
        build(scn)
    scn = load_scenario(robot="diamond")
    scn.plant["payload"]["mass_kg"] = 0.1
    with pytest.raises(ScenarioError, match="not modelled for the ARAS-Diamond"):
        build(scn)


def test_the_lab_preset_loads_with_every_effect_on() -> None:
    from paradapt.experiment import plant_effects

    b = build(load_scenario(path=LAB))
    eff = plant_effects(b)
    assert eff is not None
    on = {k for k, v in eff.as_dict().items()
          if k not in ("drum_radius_m", "friction_velocity", "seed", "wrench_t_s",
                       "wrench_frequency_hz", "wrench_bandwidth_hz", "payload_t_s")
          and v not in (0, 0.0, (), (0.0, 0.0))}
    assert on == {"cable_ea_n", "cable_damping_s", "cable_extra_length_m", "drum_inertia_kgm2",
                  "drive_coulomb", "drive_viscous", "torque_bandwidth_hz", "torque_step",
                  "static_friction", "wrench_sinusoid", "wrench_noise", "payload_kg"}
    assert b.scenario.sensors["camera_latency_jitter_s"] > 0


def _summary(tmp_path: Path, name: str, path: Path | None, sets: list[str]) -> dict:
    from paradapt.experiment import run_built

    return run_built(build(load_scenario(path=path, overrides=sets)), tmp_path / name)


def test_drum_friction_gives_the_error_an_independent_probe_measured(tmp_path: Path) -> None:
    """docs/simulation/plant-effects.md: Coulomb friction of 0.5 N at each drum, the default
    scenario, seed 0: steady RMS 9.8 / 3.5 mm (an independent script changing the rigid
    plant's efforts per period measured 9.7 / 4.3 mm); without it 0.055 / 0.066 mm."""
    s = _summary(tmp_path, "f", None, ["plant.drive_coulomb=0.5"])
    assert s["faults"] == []
    x, y = s["steady_rms_error"]
    assert 7e-3 <= x <= 13e-3 and 2.5e-3 <= y <= 6e-3, (x, y)


@pytest.mark.slow
def test_the_lab_preset_is_limited_by_the_drive_train(tmp_path: Path) -> None:
    """docs/simulation/plant-effects.md: with every effect at the Kamal-ol-molk's values
    Theorem 1's steady RMS is ~0.1 m (seed 0: 100 / 48 mm) — the drive train's friction and
    the drum's inertia, which the law does not model; the lab preset without those three
    keeps it below 1 mm (0.52 / 0.28 mm)."""
    lab = _summary(tmp_path, "lab", LAB, [])
    assert lab["faults"] == [] and min(lab["steady_rms_error"]) > 0.01
    rest = _summary(tmp_path, "rest", LAB, ["plant.drive_coulomb=0", "plant.drive_viscous=0",
                                             "plant.drum_inertia_kgm2=0"])
    assert rest["faults"] == [] and max(rest["steady_rms_error"]) < 1e-3
