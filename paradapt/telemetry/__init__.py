"""Telemetry of a run (being split by role: see :mod:`paradapt.telemetry.sender`)."""

from paradapt.telemetry.sender import (  # noqa: F401
    IMAGE_CHANNELS,
    MCAP_DECIMATION,
    CameraTap,
    ChannelSpec,
    Layout,
    LiveSink,
    McapSink,
    Sink,
    Telemetry,
    attach_camera,
    encode_json,
    has_camera,
    layout_for,
    make_telemetry,
    parse_live,
)
