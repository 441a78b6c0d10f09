"""The dual method of control.distribution (many redundant cables) against the exact
enumeration it replaces above MAX_CANDIDATES and against scipy's LP as ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from control.distribution import (
    MAX_CANDIDATES,
    candidate_count,
    distribute_wrench,
    dual_newton,
    feasible_lp,
    wrench_feasible,
    wrench_feasible_batch,
)


def _case(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, ...]:
    a = rng.normal(size=(n, m))
    lo = rng.uniform(0.0, 5.0, m)
    hi = lo + rng.uniform(1.0, 100.0, m)
    return a, lo, hi


def test_same_optimum_and_verdict_as_the_enumeration() -> None:
    rng = np.random.default_rng(1)
    feasible = 0
    for _ in range(100):
        n = int(rng.choice([2, 3, 6]))
        m = n + int(rng.integers(1, 4 if n == 6 else 5))
        assert candidate_count(m, n) <= MAX_CANDIDATES  # the enumeration runs
        a, lo, hi = _case(rng, n, m)
        w = a @ rng.uniform(lo, hi) + rng.normal(scale=rng.choice([0.0, 10.0, 100.0]), size=n)
        u1, f1 = distribute_wrench(a, w, lo, hi)
        u2, f2 = dual_newton(a, w, lo, hi, lo + 0.5 * (hi - lo))
        assert f1 == f2 == feasible_lp(a, w, lo, hi)
        assert np.all(u2 >= lo) and np.all(u2 <= hi)
        if f1:
            feasible += 1
            np.testing.assert_allclose(u2, u1, atol=1e-6 * float(hi.max()))
            np.testing.assert_allclose(a @ u2, w, atol=1e-6 * float(hi.max()))
    assert 20 < feasible < 100  # both verdicts were exercised


def test_many_cables_at_the_edge_of_the_feasible_set() -> None:
    """Wrenches a hair inside or outside the zonotope A·[lo, hi] (a support point moved
    along its normal): the verdict is the LP's, for 8 to 100 cables."""
    rng = np.random.default_rng(3)
    verdicts = set()
    for _ in range(60):
        n = int(rng.choice([2, 3, 6]))
        m = int(rng.choice([n + 7, 20, 40, 100]))
        assert candidate_count(m, n) > MAX_CANDIDATES  # the dual method runs
        a, lo, hi = _case(rng, n, m)
        nu = rng.normal(size=n)
        nu /= np.linalg.norm(nu)
        w = a @ np.where(a.T @ nu > 0, hi, lo) + rng.choice([1e-3, -1e-3, 1.0, -1.0]) * nu
        u, ok = distribute_wrench(a, w, lo, hi)
        assert ok == feasible_lp(a, w, lo, hi)
        assert np.all(u >= lo) and np.all(u <= hi)
        if ok:
            np.testing.assert_allclose(a @ u, w, atol=1e-6 * float(hi.max()))
        verdicts.add(ok)
    assert verdicts == {True, False}


def test_the_enumeration_is_never_built_for_many_cables(monkeypatch: pytest.MonkeyPatch) -> None:
    import control.distribution as dist

    def refuse(*_: object) -> np.ndarray:
        raise AssertionError("enumerated")

    monkeypatch.setattr(dist, "_candidates", refuse)
    th = 2 * np.pi * np.arange(100) / 100
    a = np.vstack([np.cos(th), np.sin(th)])
    u, ok = distribute_wrench(a, np.array([0.0, 9.81]), np.full(100, 1.0), np.full(100, 100.0))
    assert ok and abs(u @ np.sin(th) - 9.81) < 1e-9


def test_the_feasibility_check_gives_the_enumerations_verdict() -> None:
    """wrench_feasible (the pre-run check's question, stopped at the first feasible
    candidate) says what distribute_wrench's full enumeration and scipy's LP say, on
    both verdicts, for redundancies 1 to 4 and with the many-cable dual method."""
    rng = np.random.default_rng(7)
    verdicts = []
    for _ in range(300):
        n = int(rng.choice([2, 3, 6]))
        m = n + int(rng.integers(1, 5 if n < 6 else 3))
        a, lo, hi = _case(rng, n, m)
        w = a @ rng.uniform(lo, hi) + rng.normal(scale=rng.choice([0.0, 10.0, 100.0]), size=n)
        f = wrench_feasible(a, w, lo, hi)
        assert f == distribute_wrench(a, w, lo, hi)[1] == feasible_lp(a, w, lo, hi)
        verdicts.append(f)
    assert 50 < sum(verdicts) < 250  # both verdicts, often
    a, lo, hi = _case(rng, 3, 40)  # above MAX_CANDIDATES: the dual method decides
    assert candidate_count(40, 3) > MAX_CANDIDATES
    w = a @ rng.uniform(lo, hi)
    assert wrench_feasible(a, w, lo, hi) == distribute_wrench(a, w, lo, hi)[1] is True


def test_the_batched_feasibility_check_gives_each_problems_verdict() -> None:
    """wrench_feasible_batch over k problems (one robot's poses under many parameter sets)
    gives wrench_feasible's verdict for each, for redundancies 1 to 4 and above the
    enumeration's limit."""
    rng = np.random.default_rng(11)
    seen = 0
    for n, m in ((2, 3), (3, 5), (6, 8), (6, 9), (3, 7), (2, 30)):
        lo = rng.uniform(0.0, 5.0, m)
        hi = lo + rng.uniform(1.0, 100.0, m)
        a = rng.normal(size=(40, n, m))
        w = np.einsum("knm,km->kn", a, rng.uniform(lo, hi, (40, m)))
        w += rng.normal(size=(40, n)) * rng.choice([0.0, 10.0, 100.0], size=(40, 1))
        got = wrench_feasible_batch(a, w, lo, hi)
        want = [wrench_feasible(a[j], w[j], lo, hi) for j in range(40)]
        assert got.tolist() == want, (n, m)
        seen += int(got.sum())
    assert 40 < seen < 220  # both verdicts


def test_the_batched_check_is_not_fooled_by_an_essential_cable() -> None:
    """A planar point between two anti-parallel cables and a third: the pair's direction
    is fixed by the wrench (each of the two is essential, P_ii = 0). A projector formed as
    I − Aᵀ(AAᵀ)⁻¹A leaves ~1e-13 there and once called such poses feasible; the batch
    must give the LP's verdict on every one."""
    rng = np.random.default_rng(3)
    k = 300
    th = rng.uniform(0.0, 2 * np.pi, k)
    th3 = rng.uniform(0.0, 2 * np.pi, k)
    s_ = np.stack([np.cos(th), np.sin(th)], axis=1)
    s3 = np.stack([np.cos(th3), np.sin(th3)], axis=1)
    a = np.stack([s_, -s_, s3], axis=2)  # (k, 2, 3)
    lo, hi = np.full(3, 1.0), np.full(3, 100.0)
    w = rng.normal(scale=30.0, size=(k, 2))
    got = wrench_feasible_batch(a, w, lo, hi)
    want = [feasible_lp(a[j], w[j], lo, hi) for j in range(k)]
    assert got.tolist() == want
    assert 0 < sum(want) < k  # both verdicts
