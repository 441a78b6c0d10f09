"""Every package the installed code imports is one ``pip install paradapt`` brings, or one
of a named feature's extras — never a package only the test extra installs.

CI installs ``.[test]``, so a module imported at run time but declared only for the tests
would pass every test and fail on the lab PC's plain install (the polarity check's
``scipy.optimize.nnls`` on the hardware path was such a case). This reads the imports of
every source file of the installed packages (statements inside functions included) and
the dependency lists of ``pyproject.toml``.
"""

from __future__ import annotations

import re
import sys
from importlib.metadata import packages_distributions
from pathlib import Path

import tomllib

from tests.hal.test_layering import imported_modules

ROOT = Path(__file__).resolve().parents[1]
#: the packages ``pip install paradapt`` installs (pyproject: tool.setuptools.packages.find)
INSTALLED = ("control", "hal", "firmware_bridge", "vision", "sim_backend", "paradapt",
             "benchmarks")
#: extras that are not a feature of the installed code: what they add may not be imported
#: by it
NOT_RUNTIME = ("test", "docs")


def _name(requirement: str) -> str:
    """The distribution name of a requirement string, normalised (PEP 503)."""
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", requirement)
    assert m, requirement
    return re.sub(r"[-_.]+", "-", m.group(1)).lower()


def _declared() -> tuple[set[str], dict[str, set[str]]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    core = {_name(r) for r in project["dependencies"]}
    extras = {k: {_name(r) for r in v} for k, v in project["optional-dependencies"].items()}
    return core, extras


def _third_party_imports() -> dict[str, list[str]]:
    """Top-level third-party module -> the files importing it."""
    found: dict[str, list[str]] = {}
    for pkg in INSTALLED:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            for mod in imported_modules(path.read_text(encoding="utf-8")):
                top = mod.split(".")[0]
                if top in INSTALLED or top in sys.stdlib_module_names or top == "__future__":
                    continue
                found.setdefault(top, []).append(str(path.relative_to(ROOT)))
    return found


def test_the_installed_code_imports_only_what_its_install_declares() -> None:
    core, extras = _declared()
    runtime = set(core)
    for name, reqs in extras.items():
        if name not in NOT_RUNTIME:
            runtime |= reqs
    dists = packages_distributions()
    bad = []
    for module, files in sorted(_third_party_imports().items()):
        # an extra's package not installed here (pyarrow) is known by its own name
        names = {_name(d) for d in dists.get(module, [])} or {_name(module)}
        if not names & runtime:
            bad.append(f"{module} ({', '.join(sorted(names))}), imported by {', '.join(files)}")
    assert not bad, ("imported by the installed code but declared only for the tests or the "
                     "docs (add it to [project] dependencies or a feature's extra): "
                     + "; ".join(bad))


def test_the_hardware_path_needs_no_extra() -> None:
    """What the lab PC runs on the robot (the HAL, the drive checks, the control law, the
    vision) imports only the plain install's dependencies: no feature extra is needed to
    drive the robot safely."""
    core, _ = _declared()
    dists = packages_distributions()
    hardware = ("hal/", "control/", "vision/", "firmware_bridge/", "paradapt/polarity.py")
    # control/jit.py: compiled kernels when installed, else Python; firmware_bridge/capture.py:
    # decoding a capture file with the DBC afterwards (the extra ``dbc``), not the 1 kHz path
    optional = {"numba", "cantools"}
    bad = []
    for module, files in sorted(_third_party_imports().items()):
        on_path = [f for f in files if f.startswith(hardware)]
        names = {_name(d) for d in dists.get(module, [])}
        if on_path and module not in optional and not names & core:
            bad.append(f"{module}: {', '.join(on_path)}")
    assert not bad, "the hardware path imports packages outside the plain install: " + "; ".join(bad)
