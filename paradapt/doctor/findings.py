"""The doctor's report lines: a status, the check, what was found and the fix."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

PASS = "PASS"
WARN = "WARN"
FAIL = "FAIL"
SKIP = "SKIP"


@dataclass(frozen=True)
class Finding:
    """One line of the doctor's report.

    Attributes:
        status: PASS, WARN, FAIL or SKIP.
        check: short name of the check, e.g. ``rt-priority``.
        finding: what was found (with the values read).
        fix: for WARN/FAIL, what to do about it.
    """

    status: str
    check: str
    finding: str
    fix: str = ""

    def line(self) -> str:
        """The report line: ``STATUS check: finding[ -> fix: ...]``."""
        text = f"{self.status:<4} {self.check}: {self.finding}"
        if self.fix and self.status in (FAIL, WARN):
            text += f" -> fix: {self.fix}"
        return text


def failed(findings: Sequence[Finding]) -> bool:
    """True when any finding is a FAIL."""
    return any(f.status == FAIL for f in findings)
