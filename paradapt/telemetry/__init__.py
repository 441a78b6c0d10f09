"""Telemetry of a run: ``run.mcap`` and the live Foxglove view, off the control thread.

The loop hands each logged row to :meth:`~paradapt.telemetry.sender.Telemetry.observe`
(the observer hook of :class:`hal.loop.ControlLoop`); the rows to record (every
``mcap_decimation``-th, 10 by default, and the last) or to show live (``live_rate_hz``
of run time, 50 by default) are written, packed, to a pipe into a writer *process*
(``python -m paradapt.telemetry.writer``), which encodes the messages, writes
``run.mcap`` and serves the live view. One non-blocking ``os.write`` per batch of sent
rows (up to ``PIPE_BUF`` bytes, ~16 Kamal-ol-molk rows; a live row goes at once) is all
the loop's thread does: a full pipe drops the batch and counts its rows (``run.json`` →
``telemetry.dropped_rows``), the loop never waits, and no thread of ours competes with
it for the GIL (why a process: :class:`~paradapt.telemetry.sender.Telemetry`). Telemetry
cannot change control.

Channels (JSON messages with a JSON schema each, which Foxglove's Plot, State
Transitions, Raw Messages and Image panels read without setup; times are the run's
time from the first cycle, stamped on the wall clock of that cycle):

========================  ==========================================================
``/pose``                 measured (estimated) X, desired X_d, true X (simulation)
``/error``                X − X_d per axis and its norm (estimated; ``true`` in sim)
``/nu``                   the observer's ν
``/tensions``             efforts sent, the limits, saturated / feasible flags
``/estimates``            θ̂ per parameter with its truth (sim) and projection box
``/encoders``             actuator lengths q (and the cable lengths derived)
``/supervisor``           state (``active`` / ``safe_stop`` / ``stopped``) and fault
``/faults``               each fault with its reason (at the fault's time)
``/loop``                 late_us, cycle_us (real-time runs)
``/camera/{left,right}``  ``foxglove.CompressedImage`` JPEG (``--tracker vision``)
``/camera/detections``    ``foxglove.ImageAnnotations``: the marker centroids
========================  ==========================================================

The MCAP file is chunked (lz4) and flushed every ``flush_s`` (0.25 s), so a run killed
with SIGKILL leaves every message up to its last flush readable (the file then lacks
its summary: read it with ``mcap.stream_reader.StreamReader`` or ``mcap recover``).

The package by role:

* :mod:`~paradapt.telemetry.channels`: the channels, their JSON schemas and how a log row
  becomes their messages (:class:`~paradapt.telemetry.channels.Layout`);
* :mod:`~paradapt.telemetry.sender`: the loop's side, rows into the writer process
  (:class:`~paradapt.telemetry.sender.Telemetry`,
  :func:`~paradapt.telemetry.sender.make_telemetry`);
* :mod:`~paradapt.telemetry.writer`: the writer process (reads the rows, encodes, writes);
* :mod:`~paradapt.telemetry.sinks`: where the messages go, the MCAP file and the Foxglove
  live server;
* :mod:`~paradapt.telemetry.camera`: the stereo images of a vision tracker, tapped into
  the camera channels.

None of them imports numpy: the writer process starts in a fraction of a second.
"""

from paradapt.telemetry.camera import CameraTap, attach_camera, has_camera  # noqa: F401
from paradapt.telemetry.channels import IMAGE_CHANNELS, ChannelSpec, Layout, encode_json  # noqa: F401
from paradapt.telemetry.sender import MCAP_DECIMATION, Telemetry, layout_for, make_telemetry  # noqa: F401
from paradapt.telemetry.sinks import LiveSink, McapSink, Sink, parse_live  # noqa: F401
