"""firmware_bridge: the wire protocol to the drive firmware (see PROTOCOL.md).

Public API (stable; everything else is internal):

* ``codec``: messages (``Command``, ``Feedback``, ``Heartbeat``, ``EStop``, ``Sync``,
  ``Config``, ``ConfigAck``), ``encode``/``decode``, ``CommandEncoder`` (tension in N →
  a tick's frames, limits enforced at encode time), ``DriveScaling``,
  ``EncoderScaling``, ``Unwrapper``.
* ``framing``: serial COBS + CRC-16 framing, ``StreamDecoder``.
* ``links``: ``CanLink`` (python-can) and ``SerialLink`` (pyserial), ``open_link``.
* ``faults``: fault-injection wrappers at the lowest seam (bus / serial port).
* ``busload``: ``message_set_load`` and the ``python -m firmware_bridge.busload`` check.
* ``errors``: ``BridgeError`` > ``EncodeError``, ``DecodeError`` (> ``CrcError``),
  ``LinkError`` (> ``LinkTimeout``, ``BusOffError``).

Imports nothing of paradapt's other packages (stdlib, python-can, pyserial, cobs).
"""
