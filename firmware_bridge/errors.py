"""Exception tree of the firmware bridge, split by phase.

``BridgeError`` > ``EncodeError`` (a value cannot be put on the wire),
``DecodeError`` (bytes are not a valid message; ``CrcError`` is one),
``LinkError`` (the transport failed; ``LinkTimeout``, ``BusOffError``).
Decoding arbitrary bytes raises nothing but :class:`DecodeError`.
"""

from __future__ import annotations


class BridgeError(Exception):
    """Base of every firmware-bridge error."""


class EncodeError(BridgeError, ValueError):
    """A value cannot be encoded: it is out of the allowed range (the message names both)."""


class DecodeError(BridgeError):
    """Bytes received are not a valid message (wrong id, length, field value, framing)."""


class CrcError(DecodeError):
    """A serial frame's CRC-16 did not match its contents."""


class LinkError(BridgeError):
    """The transport failed: cannot open, device gone, firmware lost."""


class LinkTimeout(LinkError):
    """An expected answer did not arrive before its deadline."""


class BusOffError(LinkError):
    """The CAN controller went bus-off (or error-passive where that is treated as fatal)."""
