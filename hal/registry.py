"""Backends chosen by name, like python-can's ``interface=`` argument.

Built-in backends are imported lazily on first use; third-party ones register an
entry point in the group ``paradapt.backends`` whose value is "module:factory".
A factory takes the backend-specific keyword arguments and returns a
:class:`hal.base.Rig`.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import Any

from hal.base import Rig
from hal.errors import ConfigureError

#: built-in backends: name -> "module:factory"
BACKENDS: dict[str, str] = {
    "sim": "sim_backend.rig:open_sim_rig",
    "can": "hal.backends.can:open_can_rig",
    "serial": "hal.backends.serial:open_serial_rig",
}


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
