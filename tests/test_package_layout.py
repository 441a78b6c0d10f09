"""The folder layout shows the package boundaries (docs/development.md, "Layout").

* No source file of the application (``paradapt/``) or the simulation (``sim_backend/``)
  is longer than :data:`MAX_LINES`, except the files of :data:`LONG_FILES`, each under its
  own ceiling, and that list only shrinks: a listed file that got short enough, or is
  gone, fails until it is taken off.
* The simulated drive firmware is the package ``sim_backend/firmware/``, the telemetry
  ``paradapt/telemetry/``, the doctor ``paradapt/doctor/``; the flat modules they replace
  are gone and nothing in the repository names them any more (imports, ``python -m``
  commands, ``module:factory`` targets, the documentation).
* Inside those packages, the dependencies the docs promise: the firmware's core knows
  no transport and no plant, the telemetry imports nothing of the application but
  itself (its writer process starts without numpy), a doctor check family imports only
  the doctor's configuration, system seam and report lines (the link checks also hand
  two backends to the drive family), and every check is in the report's list.

The layering between the top-level packages is ``tests/hal/test_layering.py``'s; import
circles are ``tests/test_import_cycles.py``'s.
"""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hal.test_layering import imported_modules

ROOT = Path(__file__).resolve().parents[1]

#: the longest a source file of paradapt/ or sim_backend/ may be, lines. The files split
#: into packages were 1 100 lines of several roles each; what remains flat tops out at
#: ~660 (sim_backend/cia402_drive.py, one drive's object dictionary and state machine),
#: so 800 leaves a module room to grow and still catches the next file of many roles.
MAX_LINES = 800
#: files known to be longer, with the ceiling they must stay under until they are split:
#: the experiment runner and the sweep engine (both are being extended now; splitting
#: them is its own change)
LONG_FILES = {
    "paradapt/experiment.py": 1200,
    "paradapt/sweep.py": 1200,
}
CHECKED_DIRS = ("paradapt", "sim_backend")

#: the flat modules the packages replaced; spelled in two parts so this file does not
#: name them itself
OLD_MODULES = [a + b for a, b in (
    ("sim_backend.firmware_", "proc"), ("sim_backend.firmware_", "rig"),
    ("sim_backend.firmware_", "plant"), ("sim_backend.firmware_", "truth"),
)]
OLD_FILES = ["sim_backend/firmware.py", "paradapt/telemetry.py", "paradapt/doctor.py",
             *(m.replace(".", "/") + ".py" for m in OLD_MODULES)]
#: text files that may name a module (code, docs, deploy files, configuration)
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".sh", ".service", ".cfg", ".txt"}
SKIP_DIRS = {".git", "site", ".venv", "build", "dist", "__pycache__", ".mypy_cache",
             ".ruff_cache", ".pytest_cache", ".hypothesis"}

PACKAGES = {
    "sim_backend/firmware": ["core", "virtual_can", "process", "truth", "robot_plant",
                             "spring_plant"],
    "paradapt/telemetry": ["channels", "sender", "writer", "sinks", "camera"],
    "paradapt/doctor": ["config", "facts", "findings", "realtime", "links", "cameras",
                        "drives"],
}


def _sources() -> list[Path]:
    return sorted(p for d in CHECKED_DIRS for p in (ROOT / d).rglob("*.py"))


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def _text_files() -> list[Path]:
    out = []
    for top, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        out += [Path(top) / f for f in files if Path(f).suffix in TEXT_SUFFIXES]
    return sorted(out)


def _ours(path: Path, prefix: str) -> set[str]:
    """The modules under ``prefix`` that the file at ``path`` imports."""
    return {m for m in imported_modules(path.read_text(encoding="utf-8"))
            if m == prefix or m.startswith(prefix + ".")}


# ------------------------------------------------------------------ file length
def test_no_source_file_of_the_application_or_simulation_is_longer_than_the_limit() -> None:
    too_long = {}
    for p in _sources():
        rel = p.relative_to(ROOT).as_posix()
        n = _lines(p)
        if n > LONG_FILES.get(rel, MAX_LINES):
            too_long[rel] = n
    assert too_long == {}, (
        f"longer than {MAX_LINES} lines (or its listed ceiling): {too_long}; split the file "
        "by role into a package (docs/development.md, 'Layout')")


def test_the_list_of_long_files_only_shrinks() -> None:
    stale = {rel: (_lines(ROOT / rel) if (ROOT / rel).exists() else "gone")
             for rel in LONG_FILES
             if not (ROOT / rel).exists() or _lines(ROOT / rel) <= MAX_LINES}
    assert stale == {}, f"take these off LONG_FILES: {stale}"


def test_the_length_rule_counts_what_it_claims(tmp_path: Path) -> None:
    """The counter sees every line, the last one without a newline too."""
    f = tmp_path / "x.py"
    f.write_text("a = 1\n" * (MAX_LINES + 1) + "b = 2", encoding="utf-8")
    assert _lines(f) == MAX_LINES + 2


# ------------------------------------------------------------------ packages
@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_each_package_holds_its_modules_and_its_flat_predecessor_is_gone(package: str) -> None:
    pkg = ROOT / package
    assert (pkg / "__init__.py").is_file()
    present = {p.stem for p in pkg.glob("*.py")} - {"__init__"}
    assert present == set(PACKAGES[package])
    assert [f for f in OLD_FILES if (ROOT / f).exists()] == []


def test_nothing_in_the_repository_names_the_replaced_modules() -> None:
    found = []
    me = Path(__file__).resolve()
    for p in _text_files():
        if p.resolve() == me:
            continue
        text = p.read_text(encoding="utf-8", errors="replace")
        found += [f"{p.relative_to(ROOT)}: {m}" for m in OLD_MODULES if m in text]
    assert found == []


def test_the_packages_export_what_the_modules_did() -> None:
    """``from paradapt.telemetry import X`` and ``paradapt.doctor.X`` keep working."""
    for name, exported in (
        ("paradapt.telemetry", ["Telemetry", "make_telemetry", "layout_for", "Layout",
                                "encode_json", "IMAGE_CHANNELS", "parse_live", "McapSink",
                                "LiveSink", "attach_camera", "has_camera", "MCAP_DECIMATION"]),
        ("paradapt.doctor", ["run_checks", "CHECKS", "failed", "load_config", "parse_config",
                             "SystemFacts", "Finding", "DoctorConfig", "PASS", "FAIL",
                             "check_bus_load", "check_can", "check_odrive_drives"]),
        ("sim_backend.firmware", ["FirmwareCore", "FirmwareConfig", "PlantPort",
                                  "VirtualCanFirmware"]),
    ):
        mod = importlib.import_module(name)
        assert [n for n in exported if not hasattr(mod, n)] == []


# ------------------------------------------------------------------ inside the packages
def test_the_firmware_core_knows_no_transport_and_no_plant() -> None:
    assert _ours(ROOT / "sim_backend/firmware/core.py", "sim_backend") == set()


def test_the_telemetry_imports_nothing_of_the_application_but_itself() -> None:
    bad = {}
    for p in sorted((ROOT / "paradapt/telemetry").glob("*.py")):
        mods = {m for m in imported_modules(p.read_text(encoding="utf-8"))
                if m.split(".")[0] in ("paradapt", "sim_backend", "control", "vision",
                                       "firmware_bridge", "hal", "benchmarks")}
        mods -= {m for m in mods if m.startswith("paradapt.telemetry")}
        mods -= {"hal.logcolumns"}  # column names and units, no imports of its own
        if mods:
            bad[p.name] = mods
    assert bad == {}


def test_the_telemetry_writer_process_starts_without_numpy() -> None:
    code = ("import sys, paradapt.telemetry.writer; "
            "print(sorted(m for m in ('numpy', 'cv2', 'control', 'paradapt.experiment') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


#: what each doctor module may import of the application
DOCTOR_ALLOWED = {
    "config": {"paradapt.cli"},
    "facts": set(),
    "findings": set(),
    "realtime": {"paradapt.doctor.config", "paradapt.doctor.facts", "paradapt.doctor.findings"},
    "cameras": {"paradapt.doctor.config", "paradapt.doctor.facts", "paradapt.doctor.findings"},
    "drives": {"paradapt.doctor.config", "paradapt.doctor.facts", "paradapt.doctor.findings"},
    "links": {"paradapt.doctor.config", "paradapt.doctor.facts", "paradapt.doctor.findings",
              "paradapt.doctor.drives"},
}


def test_a_doctor_check_family_imports_only_the_doctors_seam() -> None:
    bad = {}
    for stem, allowed in DOCTOR_ALLOWED.items():
        extra = _ours(ROOT / f"paradapt/doctor/{stem}.py", "paradapt") - allowed
        if extra:
            bad[stem] = extra
    assert bad == {}


def test_every_doctor_check_is_in_the_report() -> None:
    """A check function of a family module is in ``CHECKS``, or is the bus-load check of
    a backend that ``check_bus_load`` hands on to (a check written and never run fails)."""
    doctor = importlib.import_module("paradapt.doctor")
    listed = {fn for _, fn in doctor.CHECKS}
    handed_on = {doctor.check_cia402_bus_load, doctor.check_odrive_bus_load}
    defined = set()
    for stem in ("realtime", "links", "cameras", "drives"):
        mod = importlib.import_module(f"paradapt.doctor.{stem}")
        defined |= {fn for name, fn in inspect.getmembers(mod, inspect.isfunction)
                    if name.startswith("check_") and fn.__module__ == mod.__name__}
    assert defined - listed - handed_on == set()
    assert listed <= defined
    src = inspect.getsource(doctor.check_bus_load)
    assert all(fn.__name__ in src for fn in handed_on)
    # the names in CHECKS are unique: one line of the report per check name
    names = [n for n, _ in doctor.CHECKS]
    assert len(names) == len(set(names))
