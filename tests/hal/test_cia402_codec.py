"""CiA 402 codecs: torque ↔ tension scaling, the RPDO limiter, statusword decoding, bus load."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.cia402_codec import (
    PdoCodec,
    PowerState,
    TorqueEncoder,
    TorqueScaling,
    emcy_meaning,
    emcy_text,
    is_cia402_device_type,
    max_rate_hz,
    pdo_set_load,
    power_state,
    state_name,
)

# the simulated drives' defaults: 0.8 N·m rated, direct drive, 3 cm drum: 1 ‰ = 0.02667 N
SIM = TorqueScaling(0.8, 1.0, 0.03)
GEARED = TorqueScaling(0.2, 4.5, 0.025)  # 1 ‰ = 0.036 N


def test_scaling_both_ways() -> None:
    assert SIM.newton_per_permille == pytest.approx(0.8 / 1000 / 0.03)
    assert SIM.tension_n(3000) == pytest.approx(80.0)
    assert SIM.permille_floor(80.0) == 3000  # 80 N exactly: binary noise does not lose a ‰
    assert SIM.permille_ceil(2.0) == 75  # 75 ‰ = 2.0 N exactly
    assert GEARED.tension_n(1000) == pytest.approx(0.2 * 4.5 / 0.025)
    assert GEARED.permille_floor(80.0) == 2222 and GEARED.tension_n(2222) <= 80.0
    assert GEARED.tension_n(2223) > 80.0


def test_encode_rounds_to_the_nearest_and_clamps_inwards() -> None:
    enc = TorqueEncoder(GEARED, tension_min_n=2.0, tension_max_n=80.0)
    assert (enc.min_permille, enc.max_permille) == (56, 2222)  # 2.016 N, 79.99 N: inside
    assert enc.permille(36.0) == 1000
    assert enc.permille(36.017) == 1000 and enc.permille(36.019) == 1001  # nearest ‰
    assert enc.permille(80.0) == 2222  # rounds up to 2222.2 -> 2222 (not above the limit)
    assert enc.permille(95.0) == 2222 and enc.permille(-5.0) == 56
    assert enc.clamped_count == 2
    for bad in (math.nan, math.inf, -math.inf):
        assert enc.permille(bad) == 56
    assert enc.invalid_count == 3


def test_decode_of_the_torque_is_inside_the_tension_limits() -> None:
    enc = TorqueEncoder(GEARED, tension_min_n=2.0, tension_max_n=80.0)
    assert 2.0 <= GEARED.tension_n(enc.min_permille) and GEARED.tension_n(enc.max_permille) <= 80.0


def test_limits_beyond_the_rating_or_the_wire_are_refused() -> None:
    with pytest.raises(ValueError, match=r"tension_max_n=81.0 N outside \(0, 80\] N"):
        TorqueEncoder(SIM, 0.0, 81.0)
    with pytest.raises(ValueError, match="beyond the int16 range of 0x6071"):
        TorqueEncoder(TorqueScaling(0.001, 1.0, 0.03), 0.0, 80.0)
    with pytest.raises(ValueError, match="gear_ratio=0.0 must be finite and > 0"):
        TorqueScaling(0.8, 0.0, 0.03)


@settings(max_examples=400, deadline=None)
@given(tension=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.floats(min_value=-1e3, max_value=1e3)),
       t_min=st.floats(min_value=0.0, max_value=40.0),
       t_max=st.floats(min_value=40.0, max_value=80.0),
       rated=st.floats(min_value=0.05, max_value=5.0),
       gear=st.floats(min_value=1.0, max_value=50.0),
       radius=st.floats(min_value=0.01, max_value=0.1))
def test_no_rpdo_outside_the_limits_for_any_tension(tension: float, t_min: float, t_max: float,
                                                    rated: float, gear: float, radius: float) -> None:
    scaling = TorqueScaling(rated, gear, radius)
    try:
        enc = TorqueEncoder(scaling, t_min, t_max)
    except ValueError:
        return  # a scaling the int16 torque cannot carry is refused at configure
    frame = PdoCodec.rpdo(0x000F, enc.permille(tension))
    cw, permille = PdoCodec.RPDO.unpack(frame)
    assert cw == 0x000F and len(frame) == 4
    assert enc.min_permille <= permille <= enc.max_permille
    assert scaling.tension_n(permille) <= t_max * (1 + 1e-9) <= 80.0 * (1 + 1e-9)
    if enc.min_permille < enc.max_permille:
        assert scaling.tension_n(permille) >= t_min * (1 - 1e-9)


def test_pdo_golden_bytes() -> None:
    assert PdoCodec.rpdo(0x000F, 1500) == bytes([0x0F, 0x00, 0xDC, 0x05])
    assert PdoCodec.rpdo(0x0002, -1) == bytes([0x02, 0x00, 0xFF, 0xFF])
    assert PdoCodec.tpdo(bytes([0x37, 0x02, 0xFF, 0xFF, 0xFF, 0x7F])) == (0x0237, 0x7FFFFFFF, None)
    assert PdoCodec.tpdo(bytes([0x37, 0x02, 0, 0, 0, 0x80, 0x10, 0x00])) == (0x0237, -(1 << 31), 16)


@pytest.mark.parametrize(("sw", "state"), [
    (0x0000, PowerState.NOT_READY_TO_SWITCH_ON), (0x0250, PowerState.SWITCH_ON_DISABLED),
    (0x0231, PowerState.READY_TO_SWITCH_ON), (0x0233, PowerState.SWITCHED_ON),
    (0x0237, PowerState.OPERATION_ENABLED), (0x0617, PowerState.QUICK_STOP_ACTIVE),
    (0x021F, PowerState.FAULT_REACTION_ACTIVE), (0x0218, PowerState.FAULT),
])
def test_statusword_decoding(sw: int, state: PowerState) -> None:
    assert power_state(sw) is state


def test_names_for_refusals() -> None:
    assert state_name(0x0237) == "operation enabled (statusword 0x0237)"
    assert state_name(None) == "unknown (no statusword)"
    assert emcy_text(0x2310) == "EMCY 0x2310 (continuous over-current (motor side))"
    assert emcy_meaning(0x8250) == "RPDO timeout"
    assert emcy_meaning(0x4399) == "temperature (class 0x4000)"
    assert emcy_meaning(0x8FFF) == "monitoring (class 0x8000)"
    assert is_cia402_device_type(0x00020192) and is_cia402_device_type(0x00040192)
    assert not is_cia402_device_type(0x000F0191)


def test_bus_load_of_the_pdo_set() -> None:
    """SYNC + 3 RPDO (4 bytes) + 3 TPDO (8 bytes) at 1 kHz on 1 Mbit/s is
    61.7 % nominal, 74.5 % worst case; with 6-byte TPDOs 68.5 % worst case and 56.9 %
    nominal (47 + 3 x 79 + 3 x 95 = 569 bit; not 54.7 %)."""
    full = pdo_set_load(1000, 3, 1_000_000, tpdo_bytes=8, heartbeat_period_s=0)
    assert (round(full.nominal, 4), round(full.worst_case, 4)) == (0.617, 0.745)
    short = pdo_set_load(1000, 3, 1_000_000, tpdo_bytes=6, heartbeat_period_s=0)
    assert (round(short.nominal, 4), round(short.worst_case, 4)) == (0.569, 0.685)
    # heartbeats at 10 Hz add 3 x 65 bit x 10 / 1e6 = 0.195 %
    hb = pdo_set_load(1000, 3, 1_000_000, tpdo_bytes=6, heartbeat_period_s=0.1)
    assert hb.worst_case == pytest.approx(0.685 + 0.00195)
    # (70 % - 0.195 %) x 1e6 bit/s / 745 bit = 936.97 Hz; / 685 bit = 1019.05 Hz
    assert max_rate_hz(3, 1_000_000, tpdo_bytes=8) == 936
    assert max_rate_hz(3, 1_000_000, tpdo_bytes=6) == 1019


def test_no_rpdo_on_the_wire_outside_the_limits_for_any_tension() -> None:
    """The backend's own send path, configured against simulated drives (lockstep): every
    RPDO a tick puts on the bus carries a torque inside the limits, NaN/inf included."""
    from pathlib import Path

    import can
    from hypothesis import HealthCheck

    from tests.hal._cia402 import open402

    lab = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab-cia402.yaml"
    b, rig, _ = open402({"interface": "virtual", "lockstep": True, "config": str(lab)})
    rig.configure()
    bus = rig.info["bus"]
    lo, hi = rig.info["config"].tension_min_n, rig.info["config"].tension_max_n
    assert (lo, hi) == (2.0, 80.0)
    tap = can.Bus(interface="virtual", channel=rig.info["config"].can_channel)
    floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.sampled_from([0.0, 2.0, 80.0, 80.0000001, -0.0, 1e308]))

    @settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck))
    @given(st.lists(floats, min_size=3, max_size=3))
    def check(tensions: list[float]) -> None:
        assert bus.send_tick(0.0, tensions) == 3
        frames = []
        while (m := tap.recv(0.0)) is not None:
            frames.append(m)
        rpdos = [m for m in frames if 0x201 <= m.arbitration_id <= 0x203]
        assert [m.arbitration_id for m in frames] == [0x201, 0x202, 0x203, 0x80]
        for m, enc in zip(rpdos, bus.encoders, strict=True):
            cw, permille = PdoCodec.RPDO.unpack(bytes(m.data))
            assert cw == 0x000F
            assert enc.min_permille <= permille <= enc.max_permille
            assert lo - 1e-9 <= enc.scaling.tension_n(permille) <= hi + 1e-9

    try:
        check()
    finally:
        tap.shutdown()
        rig.shutdown()


def test_bench_bus_figures_and_tick_codecs_run() -> None:
    from benchmarks.cia402 import _canopen_tick, _struct_tick, bus_figures

    fig = bus_figures()
    assert fig["tpdo_8_bytes"]["worst_case"] == 0.747  # 74.5 % + 0.195 % heartbeats
    assert fig["tpdo_6_bytes"]["worst_case"] == 0.6869
    assert (fig["tpdo_8_bytes"]["max_rate_hz_at_70pct"], fig["tpdo_6_bytes"]["max_rate_hz_at_70pct"]) == (
        936.0, 1019.0)
    _struct_tick()()
    _canopen_tick()()  # canopen's PdoMap path does the same work (measured, not asserted)
