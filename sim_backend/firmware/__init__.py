"""The simulated drive firmware: the drives behind the project's own protocol.

One simulated drive, by role:

* :mod:`~sim_backend.firmware.core`: the firmware itself, independent of the transport
  (the per-drive state machine, SYNC, the command watchdog, the current limit, encoder
  counts, configuration, heartbeats, e-stop, brakes) and the :class:`PlantPort` it drives;
* :mod:`~sim_backend.firmware.virtual_can`: the firmware on a python-can ``virtual`` bus
  in the host's process (lockstep, or its own real-time thread), with the link faults;
* :mod:`~sim_backend.firmware.process`: the firmware as a separate process behind a
  pseudo-terminal or a socket (the serial link), ``python -m sim_backend.firmware.process``;
* :mod:`~sim_backend.firmware.truth`: the plant's true state shared out of that process
  (shared memory, a seqlock);
* :mod:`~sim_backend.firmware.robot_plant`: the robot's plant as the firmware's
  ``PlantPort``, recording the tensions applied, and the factory the process builds it by;
* :mod:`~sim_backend.firmware.spring_plant`: a stand-in plant of independent spring-loaded
  cables (tests, and the process when no robot is given).

The names most callers need are importable from the package itself.
"""

from sim_backend.firmware.core import FirmwareConfig, FirmwareCore, FirmwareStats, PlantPort  # noqa: F401
from sim_backend.firmware.virtual_can import VirtualCanFirmware, realtime_can_firmware  # noqa: F401
