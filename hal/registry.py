"""Backends chosen by name, like python-can's ``interface=`` argument.

Backends are registered by the layer that composes rigs (:func:`register_backend`)
and imported lazily on first use; third-party ones register an entry point in the
group ``paradapt.backends`` whose value is "module:factory".
A factory takes the backend-specific keyword arguments and returns a
:class:`hal.base.Rig`.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import Any

from hal.base import Rig
from hal.errors import ConfigureError

#: registered backends: name -> "module:factory". Empty in the HAL itself: whoever
#: composes rigs registers its providers (:func:`register_backend`; ``paradapt``
#: registers ``sim``, ``can`` and ``serial``), so that ``hal`` names no simulation and no
#: application module.
BACKENDS: dict[str, str] = {}


def register_backend(name: str, target: str) -> None:
    """Make ``open_rig(name, ...)`` call the factory ``target`` ("module:factory",
    imported on first use); the first registration of a name wins."""
    BACKENDS.setdefault(name, target)


def available_backends() -> dict[str, str]:
    """Built-in and entry-point backends, name -> target."""
    found = dict(BACKENDS)
    for ep in entry_points(group="paradapt.backends"):
        found.setdefault(ep.name, ep.value)
    return found


def open_rig(backend: str, **kwargs: Any) -> Rig:
    """Build the rig of ``backend`` (devices UNCONFIGURED; call ``configure()`` next).

    Raises:
        ConfigureError: unknown backend (the message lists the available ones) or a
            backend module that cannot be imported.
    """
    known = available_backends()
    if backend not in known:
        raise ConfigureError(f"backend={backend!r} unknown; available: {', '.join(sorted(known))}")
    module, _, attr = known[backend].partition(":")
    try:
        factory = getattr(import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigureError(f"backend {backend!r} ({known[backend]}) is not available: {exc}") from exc
    return factory(**kwargs)
