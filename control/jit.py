"""Whether this process compiles with numba: the one place that decides.

The compiled kernels (the ARAS-Diamond's plant and step, the described robots' step, the
run log's CSV formatter) each keep a pure-Python / numpy path with equal results; they
ask :func:`njit` for the decorator and run that path when it returns None.
"""

from __future__ import annotations

import os
import types
from collections.abc import Callable
from typing import Any


def njit() -> Any | None:
    """``numba.njit(cache=True, nogil=True)`` — compiled on first use, cached on disk, the
    interpreter lock released inside — or None when numba is not installed or the
    environment sets ``PARADAPT_NO_NUMBA`` to anything but "" or "0"."""
    if os.environ.get("PARADAPT_NO_NUMBA", "") not in ("", "0"):
        return None
    try:
        import numba
    except ImportError:
        return None
    return numba.njit(cache=True, nogil=True)


class LazyKernels:
    """Kernels compiled on first demand, once per process, that can be switched off.

    ``build(jit)`` compiles and returns the kernels (any object) with the decorator of
    :func:`njit`; :meth:`get` calls it the first time it is asked while enabled (None
    without numba, and from then on), :meth:`use` switches the kernels off or on for
    what is built afterwards — benchmarks and agreement tests compare both paths in one
    process — and returns the previous setting.
    """

    def __init__(self, build: Any) -> None:
        self._build = build
        self._tried = False
        self._kernels: Any = None
        self.enabled = True

    def use(self, enabled: bool) -> bool:
        old, self.enabled = self.enabled, bool(enabled)
        return old

    def get(self) -> Any:
        if not self.enabled:
            return None
        if not self._tried:
            self._tried = True
            jit = njit()
            self._kernels = self._build(jit) if jit is not None else None
        return self._kernels


def rebind(fn: Callable[..., Any], names: dict[str, Any]) -> Callable[..., Any]:
    """``fn`` with the globals in ``names`` (the kernels it calls, already compiled) in place
    of its module's: numba compiles a call to a global Python function only when that
    global is itself a jitted function."""
    glb = dict(fn.__globals__)
    glb.update(names)
    new = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    new.__qualname__ = fn.__qualname__
    new.__module__ = fn.__module__
    return new
