"""What ``--can-log`` and python-can's own configuration add to the ``can`` backend,
kept out of :mod:`hal.backends.can` so that backend changes in a few lines only.

* :func:`python_can_defaults`: with neither ``--interface`` nor ``--config``, the
  interface, channel and bitrate come from python-can's configuration (``~/.canrc``,
  ``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``), as python-can users expect;
  otherwise the options and the lab configuration file rule and python-can's is unread.
* :func:`capture_request` / :func:`capture_link`: the frame capture
  (:class:`firmware_bridge.capture.CaptureBus`) composed around the bus where the link
  opens it, outermost, so the file holds what the host's link sent and received.
"""

from __future__ import annotations

from typing import Any

from firmware_bridge.capture import CaptureBus, check_capture_path, python_can_config
from hal.config import HardwareConfigError


def python_can_defaults(interface: str | None, channel: str | None, config: str | None,
                        opts: dict[str, Any]) -> tuple[str | None, str | None, dict[str, Any]]:
    """(interface, channel, opts) with python-can's configuration filled in where
    neither an option nor ``--config`` gives one.

    Raises:
        HardwareConfigError: python-can's configuration names an unknown interface.
    """
    if interface is not None or config is not None:
        return interface, channel, opts
    try:
        pc = python_can_config()
    except ValueError as exc:
        raise HardwareConfigError(str(exc)) from None
    out = dict(opts)
    if out.get("bitrate") is None and pc.get("bitrate"):
        out["bitrate"] = int(pc["bitrate"])
    return pc.get("interface"), channel or pc.get("channel"), out


def capture_request(can_log: str | None) -> dict[str, Any]:
    """A holder for the capture of ``can_log`` (checked now, opened with the link; empty
    dict when no capture was asked for). ``holder["bus"]`` is the CaptureBus once open.

    Raises:
        HardwareConfigError: an extension python-can has no writer for here, or a
            directory that does not exist.
    """
    if can_log is None:
        return {}
    try:
        return {"path": str(check_capture_path(can_log))}
    except ValueError as exc:
        raise HardwareConfigError(str(exc)) from None


def capture_link(link: Any, holder: dict[str, Any], channel: str | None) -> Any:
    """``link`` with its bus wrapped in the capture of ``holder`` (unchanged without one)."""
    if holder.get("path"):
        link.bus = holder["bus"] = CaptureBus(link.bus, holder["path"], channel)
    return link
