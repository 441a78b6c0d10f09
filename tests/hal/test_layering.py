"""The import graph: ``hal`` imports only ``control``,
``firmware_bridge``, ``vision`` and third-party packages; ``control`` and
``firmware_bridge`` import nothing of ours but themselves. Imports are read with
``ast`` (also those inside functions) together with the module names given to
``importlib.import_module`` / ``__import__`` as literals, so a lazy import counts."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: our top-level packages (everything else is the standard library or third-party)
OURS = {p.name for p in ROOT.iterdir() if (p / "__init__.py").exists()}
ALLOWED = {
    "hal": {"hal", "control", "firmware_bridge", "vision"},
    "control": {"control"},
    "firmware_bridge": {"firmware_bridge"},
}


#: a "module:factory" target (a registry entry) in the simulation or the application
#: (plain dotted names are also logger names, "paradapt.rt", and the entry-point group)
MODULE_NAME = re.compile(r"(sim_backend|paradapt)(\.\w+)*:\w+")


def imported_modules(source: str) -> set[str]:
    """Absolute module names ``source`` imports (statements and literal dynamic imports)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Call) and node.args:
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            arg = node.args[0]
            if name in ("import_module", "__import__") and isinstance(arg, ast.Constant) and (
                    isinstance(arg.value, str)):
                found.add(arg.value)
    return found


def foreign_imports(package: str) -> list[str]:
    """``file: module`` for each import of one of our packages that ``package`` may not use."""
    bad = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for mod in sorted(imported_modules(path.read_text(encoding="utf-8"))):
            top = mod.split(".")[0]
            if top in OURS and top not in ALLOWED[package]:
                bad.append(f"{path.relative_to(ROOT)}: {mod}")
    return bad


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_what_its_layer_may(package: str) -> None:
    assert foreign_imports(package) == []


def test_the_import_reader_sees_every_kind_of_import() -> None:
    src = ("import sim_backend.rig\nfrom paradapt import cli\nfrom . import sibling\n"
           "def f():\n    from sim_backend.firmware import X\n"
           "    importlib.import_module('paradapt.backends')\n")
    assert imported_modules(src) == {"sim_backend.rig", "paradapt", "sim_backend.firmware",
                                     "paradapt.backends"}


def test_no_module_name_of_the_simulation_or_application_in_hal() -> None:
    """Not even as a registry target string ("module:factory" is an import too)."""
    for path in sorted((ROOT / "hal").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert not MODULE_NAME.fullmatch(node.value), (
                    f"{path.relative_to(ROOT)}: {node.value!r}")
