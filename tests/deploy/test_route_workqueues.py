"""deploy/route-workqueues.sh: the lab PC's explicit opt-in to route the kernel's unbound
work queues (exercised on a stand-in mask file, never the machine's)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "deploy" / "route-workqueues.sh"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["sh", str(SCRIPT), *args], capture_output=True, text=True, check=False)


def test_routes_prints_the_old_mask_and_restores(tmp_path: Path) -> None:
    mask = tmp_path / "cpumask"
    mask.write_text("3\n")
    got = _run("--mask-file", str(mask), "0")
    assert got.returncode == 0 and mask.read_text() == "1"
    assert "was 3" in got.stdout
    assert _run("--mask-file", str(mask), "--restore", "3").returncode == 0
    assert mask.read_text() == "3"


def test_dry_run_and_refusals_leave_the_file_alone(tmp_path: Path) -> None:
    mask = tmp_path / "cpumask"
    mask.write_text("3\n")
    dry = _run("--dry-run", "--mask-file", str(mask), "0")
    assert dry.returncode == 0 and "echo 1 >" in dry.stdout
    n = os.cpu_count() or 1
    bad = _run("--mask-file", str(mask), str(n + 5))
    assert bad.returncode == 2 and f"allowed: 0..{n - 1}" in bad.stderr
    assert _run("--mask-file", str(mask), "x").returncode == 2
    assert _run("--mask-file", str(mask), "--restore", "zz").returncode == 2
    assert _run().returncode == 2
    assert mask.read_text() == "3\n"
