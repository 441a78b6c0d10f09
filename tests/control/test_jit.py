"""control.jit: the one switch for numba (PARADAPT_NO_NUMBA, the per-module switch, one
compilation per process)."""

from __future__ import annotations

import pytest

from control.jit import LazyKernels, njit, rebind


def test_no_numba_in_the_environment_means_no_decorator(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARADAPT_NO_NUMBA", "1")
    assert njit() is None
    kernels = LazyKernels(lambda jit: {"built": jit})
    assert kernels.get() is None


def test_lazy_kernels_build_once_and_switch_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("control.jit.njit", lambda: (lambda f: f))  # a stand-in decorator
    builds: list[object] = []

    def build(jit: object) -> dict[str, object]:
        builds.append(jit)
        return {"k": 1}

    kernels = LazyKernels(build)
    assert kernels.use(False) is True  # the previous setting
    assert kernels.get() is None and builds == []  # off: not even built
    assert kernels.use(True) is False
    first = kernels.get()
    assert first == {"k": 1} and kernels.get() is first and len(builds) == 1


def _callee() -> int:
    return 1


def _caller() -> int:
    return _callee() + 1


def test_rebind_resolves_the_callee_to_the_one_given() -> None:
    fast = rebind(_caller, {"_callee": lambda: 41})
    assert fast() == 42 and _caller() == 2
    assert fast.__qualname__ == _caller.__qualname__ and fast.__module__ == _caller.__module__
