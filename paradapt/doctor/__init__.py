"""``paradapt doctor``: check that this machine can drive the robot, and say what to fix.

Every check reads the system only through one :class:`SystemFacts` object (files, the
``ip`` command, resource limits, the cameras, the calibration file, the bus-load model),
so tests replace that object and exercise each check passing and failing without root,
hardware or a real-time kernel.

Each check returns one or more :class:`Finding` lines: ``PASS``, ``WARN`` (works, but
worse than it should be), ``FAIL`` (fix before a run; the line says how) or ``SKIP``
(not used by the configured backend). :func:`run_checks` never raises: an unexpected
exception inside a check becomes a ``FAIL`` line that names it.

The doctor reads the ``hardware`` section of the lab configuration (see
``deploy/kamal-lab.yaml``) and the drive count from ``robot.drives``; every other
top-level section is ignored.

The checks by family: :mod:`~paradapt.doctor.realtime` (limits, kernel, governor),
:mod:`~paradapt.doctor.links` (CAN, serial, bus load), :mod:`~paradapt.doctor.cameras`
(cameras, calibration), :mod:`~paradapt.doctor.drives` (CiA 402 and ODrive nodes); what
they read the system through, :mod:`~paradapt.doctor.facts`; what they check against,
:mod:`~paradapt.doctor.config`; their report lines, :mod:`~paradapt.doctor.findings`.
A new check is a function ``(DoctorConfig, SystemFacts) -> list[Finding]`` in its
family's module and a line of :data:`CHECKS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from paradapt.doctor.cameras import check_calibration, check_cameras  # noqa: F401
from paradapt.doctor.config import (  # noqa: F401
    BACKENDS,
    FPS_TOLERANCE,
    MAX_BUS_LOAD,
    REQUIRED_RTPRIO,
    WANT_LATENCY_TIMER_MS,
    CameraConfig,
    CanConfig,
    DoctorConfig,
    SerialConfig,
    load_config,
    parse_config,
)
from paradapt.doctor.drives import (  # noqa: F401
    check_cia402_bus_load,
    check_cia402_drives,
    check_odrive_bus_load,
    check_odrive_drives,
)
from paradapt.doctor.facts import (  # noqa: F401
    CALIBRATION_SIZE_KEYS,
    CalibrationInfo,
    CameraProbe,
    CommandResult,
    SystemFacts,
)
from paradapt.doctor.findings import FAIL, PASS, SKIP, WARN, Finding, failed  # noqa: F401
from paradapt.doctor.links import check_bus_load, check_can, check_serial  # noqa: F401
from paradapt.doctor.realtime import (  # noqa: F401
    check_governor,
    check_memlock,
    check_preemption,
    check_rt_priority,
)

#: one check: the configuration and the system in, its report lines out
Check = Callable[[DoctorConfig, SystemFacts], list[Finding]]

#: The checks in report order.
CHECKS: tuple[tuple[str, Check], ...] = (
    ("rt-priority", check_rt_priority),
    ("memlock", check_memlock),
    ("kernel-preemption", check_preemption),
    ("cpu-governor", check_governor),
    ("can-interface", check_can),
    ("serial-port", check_serial),
    ("cameras", check_cameras),
    ("calibration", check_calibration),
    ("bus-load", check_bus_load),
    ("cia402-drives", check_cia402_drives),
    ("odrive-drives", check_odrive_drives),
)


def run_checks(
    cfg: DoctorConfig,
    facts: SystemFacts | None = None,
    checks: Sequence[tuple[str, Check]] = CHECKS,
) -> list[Finding]:
    """Run every check; never raises (a check that raises becomes a FAIL line naming it)."""
    facts = facts or SystemFacts()
    out: list[Finding] = []
    for name, check in checks:
        try:
            out.extend(check(cfg, facts))
        except Exception as exc:  # the doctor must report, not crash
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"the check itself failed: {type(exc).__name__}: {exc}",
                    "report this as a paradapt bug with the line above",
                )
            )
    return out
