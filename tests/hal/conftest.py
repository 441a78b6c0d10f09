"""Fixtures shared by the HAL tests."""

from __future__ import annotations

import pytest

import hal.rt as rt
from tests.hal._fake_time import FakeTime


@pytest.fixture
def fake_time(monkeypatch: pytest.MonkeyPatch) -> FakeTime:
    """:mod:`hal.rt`'s clock and sleep replaced by a :class:`FakeTime`."""
    ft = FakeTime()
    monkeypatch.setattr(rt.time, "monotonic", ft.monotonic)
    monkeypatch.setattr(rt.time, "sleep", ft.sleep)
    return ft
