"""The suite's skip policy: a test may skip only for a facility this machine lacks.

Every skip's reason must match one of :data:`ALLOWED_SKIPS`, and the facility it names
must really be missing here (each entry carries a check that says so): a test that skips
because the outcome it checks went wrong, or claims a missing package that is installed,
fails the session. The terminal summary counts the skips by reason, so CI's log shows
what was not run and why.

The list, with what each check looks at:

- no SocketCAN: the kernel refuses an ``AF_CAN`` raw socket on ``vcan0``;
- no SCHED_FIFO: ``sched_setscheduler`` refuses real-time priority;
- an optional package not installed (``numba``, ``ray``, ``optuna``, ``mujoco``,
  ``rosbags``, ``mkdocs``, ...): ``importlib`` cannot find it (or, for numba,
  ``PARADAPT_NO_NUMBA`` is set);
- a system tool too old or absent (``systemd-analyze``, ``udevadm verify``, ``/dev/full``,
  CPU affinity, Linux process semantics);
- a machine stall measured before a real-time run's fault, long enough to explain that
  fault under the limits the test set (``tests/hal/_rt.py`` decides; its reason starts
  ``machine stall:``).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import socket
import sys
from collections import Counter
from collections.abc import Callable

import pytest


def _no_socketcan() -> bool:
    if not hasattr(socket, "AF_CAN"):
        return True
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)  # type: ignore[attr-defined]
    except OSError:
        return True
    try:
        s.bind(("vcan0",))
    except OSError:
        return True
    finally:
        s.close()
    return False


def _no_sched_fifo() -> bool:
    if not hasattr(os, "sched_setscheduler"):
        return True
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return True
    os.sched_setscheduler(0, before[0], before[1])
    return False


def _module_missing(name: str) -> bool:
    if name == "numba" and os.environ.get("PARADAPT_NO_NUMBA"):
        return True
    try:
        return importlib.util.find_spec(name) is None
    except (ImportError, ValueError):
        return True


def _import_named(reason: str) -> bool:
    m = re.search(r"could not import '([\w.]+)'", reason)
    return bool(m) and _module_missing(m.group(1).split(".")[0])


#: (pattern of the skip reason, check that the facility is really missing here)
ALLOWED_SKIPS: tuple[tuple[str, Callable[[str], bool]], ...] = (
    (r"SocketCAN|AF_CAN|no vcan0", lambda r: _no_socketcan()),
    (r"SCHED_FIFO is not permitted", lambda r: _no_sched_fifo()),
    (r"numba is not installed", lambda r: _module_missing("numba")),
    (r"could not import '", _import_named),
    (r"systemd-analyze not installed", lambda r: shutil.which("systemd-analyze") is None),
    (r"udevadm verify needs systemd", lambda r: True),
    (r"no /dev/full", lambda r: not os.path.exists("/dev/full")),
    (r"no CPU affinity", lambda r: not hasattr(os, "sched_getaffinity")),
    (r"Linux process semantics", lambda r: sys.platform != "linux"),
    (r"^machine stall: ", lambda r: True),
)

_skips: list[tuple[str, str]] = []


def skip_allowed(reason: str) -> bool:
    """Whether a skip with this reason names a facility that is really missing here."""
    return any(re.search(pat, reason) and check(reason) for pat, check in ALLOWED_SKIPS)


def _reason(report: pytest.TestReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        text = str(longrepr[2])
    else:
        text = str(longrepr)
    return text.removeprefix("Skipped: ")


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config,
                                  items: list[pytest.Item]) -> None:
    """Run the tests marked ``slow`` first, each group in collection order.

    On two workers (``-n auto --dist worksteal``) the suite ends when the last test
    does: the long closed-loop runs, collected late (robots/, sim_backend/), would
    otherwise be what one worker is still running while the other has nothing left.
    Started first, they are spread over both workers and the run ends on short tests.
    Every worker sorts the same collection the same way (a stable sort)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        _skips.append((report.nodeid, _reason(report)))


def _is_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, exitstatus: int,
                            config: pytest.Config) -> None:
    if _is_worker(config):
        return
    by_reason = Counter(reason for _, reason in _skips)
    terminalreporter.write_sep("-", f"skip policy: {len(_skips)} skipped")
    for reason, n in sorted(by_reason.items()):
        verdict = "allowed" if skip_allowed(reason) else "NOT ALLOWED"
        terminalreporter.write_line(f"{n:4d} x {verdict}: {reason}")
    bad = [(node, reason) for node, reason in _skips if not skip_allowed(reason)]
    for node, reason in bad:
        terminalreporter.write_line(
            f"skip policy: {node} skipped for a reason that is not a missing facility "
            f"of this machine: {reason!r} (tests/conftest.py ALLOWED_SKIPS)", red=True)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _is_worker(session.config):
        return
    if any(not skip_allowed(reason) for _, reason in _skips) and session.exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
