"""The search over an effect's multiples: levels, early stops, the boundary found."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from paradapt.margins.spec import SEARCHES

# --------------------------------------------------------------------------- the search


@dataclass(frozen=True)
class Trial:
    """One run: a law on a plant engine with one effect at one multiple, one seed.
    ``effect`` is :data:`BASELINE` (every effect off) with multiple 0."""

    engine: str
    law: str
    effect: str
    multiple: float
    seed: int


@dataclass
class Outcome:
    """What one run gave, as the search reads it."""

    passed: bool
    steady_rms: list[float]
    reason: str = ""


@dataclass
class Level:
    """One multiple of a search: the seeds' outcomes and the verdict."""

    multiple: float
    outcomes: dict[int, Outcome] = field(default_factory=dict)
    verdict: bool | None = None  # True pass, False fail, None open
    first_fail: int | None = None


class LevelSearch:
    """The search over one grid for one law and effect (a state machine).

    :meth:`wanted` says which seeds of which level to run next; :meth:`feed` takes the
    outcomes. ``bisect`` keeps ``lo`` (largest level known to pass, -1: none) and ``hi``
    (smallest known to fail, ``len(levels)``: none) and tests the middle; ``step`` tests
    upwards. A level fails at its first failing seed (in seed order) and passes when every
    seed passed.
    """

    def __init__(self, multiples: Sequence[float], seeds: Sequence[int], mode: str = "bisect"):
        if mode not in SEARCHES:
            raise ValueError(f"search={mode!r}; allowed: {', '.join(SEARCHES)}")
        self.multiples = list(multiples)
        self.seeds = list(seeds)
        self.mode = mode
        self.lo, self.hi = -1, len(self.multiples)
        self.levels: dict[int, Level] = {}
        self.current: int | None = self._next()
        self.runs = 0

    def _next(self) -> int | None:
        if self.hi - self.lo <= 1:
            return None
        return self.lo + 1 if self.mode == "step" else (self.lo + self.hi) // 2

    @property
    def done(self) -> bool:
        return self.current is None

    def wanted(self, budget: int = 1) -> list[tuple[float, int]]:
        """Up to ``budget`` (multiple, seed) pairs of the current level not yet run, in
        seed order (more than one: run in parallel, speculatively)."""
        if self.current is None:
            return []
        lv = self.levels.setdefault(self.current, Level(self.multiples[self.current]))
        todo = [s for s in self.seeds if s not in lv.outcomes]
        return [(lv.multiple, s) for s in todo[:max(1, budget)]]

    def feed(self, multiple: float, seed: int, outcome: Outcome) -> None:
        """Record one run's outcome and advance when the level is decided."""
        if self.current is None:
            return
        lv = self.levels.setdefault(self.current, Level(self.multiples[self.current]))
        if multiple != lv.multiple or seed in lv.outcomes:
            return
        lv.outcomes[seed] = outcome
        self.runs += 1
        # a level fails at its first failing seed in seed order: every earlier seed known
        for s in self.seeds:
            if s not in lv.outcomes:
                break
            if not lv.outcomes[s].passed:
                lv.verdict, lv.first_fail = False, s
                break
        else:
            lv.verdict = True
        if lv.verdict is None and any(not o.passed for o in lv.outcomes.values()):
            # a later seed failed while an earlier one is still out: the level fails
            # whatever the earlier gives (it is recorded when it arrives, not waited for)
            lv.verdict = False
            lv.first_fail = min(s for s, o in lv.outcomes.items() if not o.passed)
        if lv.verdict is None:
            return
        if lv.verdict:
            self.lo = self.current
        else:
            self.hi = self.current
        self.current = self._next()

    @property
    def margin(self) -> float | None:
        """The largest passing multiple (None: the lowest failed)."""
        return self.multiples[self.lo] if self.lo >= 0 else None

    @property
    def bounded_above(self) -> bool:
        """False when the highest multiple passed (the margin is at least it)."""
        return self.hi < len(self.multiples)


def run_search(multiples: Sequence[float], seeds: Sequence[int],
               passes: Callable[[float, int], bool], mode: str = "bisect") -> LevelSearch:
    """Search one grid with a pass/fail function of (multiple, seed), one run at a time
    (what the tests drive; the margins driver interleaves many searches)."""
    s = LevelSearch(multiples, seeds, mode)
    while not s.done:
        for m, seed in s.wanted(1):
            s.feed(m, seed, Outcome(bool(passes(m, seed)), []))
    return s
