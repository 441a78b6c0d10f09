"""A monotonic clock the test moves by hand, for the real-time clock's tests (the
``fake_time`` fixture in ``tests/hal/conftest.py`` puts it in place of ``hal.rt``'s)."""

from __future__ import annotations


class FakeTime:
    """``monotonic`` and ``sleep`` for :mod:`hal.rt`; sleep advances the clock exactly."""

    def __init__(self) -> None:
        self.t = 100.0

    def monotonic(self) -> float:
        self.t += 1e-7  # every read costs a little, so spinning ends
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s
