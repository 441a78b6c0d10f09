"""A fixed pure-Python workload timed on this machine, so that figures measured on
different machines (or under different load) can be compared: divide by it."""

from __future__ import annotations

import time


def pure_python_reference_s(n: int = 2_000_000) -> float:
    """Seconds for ``n`` additions in a plain Python loop (best of 3), scaled to
    10 M additions: 1.6–3.5 s on the project's 2-core VM, ~1 s on a 2025 desktop core."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        acc = 0
        for i in range(n):
            acc += i
        best = min(best, time.perf_counter() - t0)
    return best * (10_000_000 / n)  # scaled to 10 M additions
