"""The documentation site builds with ``mkdocs build --strict`` (broken links, missing
references, a page naming a key no validator accepts: each fails the build), offline,
and its key reference pages hold the validators' keys."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from paradapt import keyref

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_site_builds_strict(tmp_path: Path) -> None:
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        pytest.importorskip(module, reason="the docs extra is not installed: pip install '.[docs]'")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(site)], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    for page, family in (("scenario-keys", "scenario"), ("hardware-keys", "hardware"),
                         ("robot-keys", "robot")):
        html = (site / "reference" / page / "index.html").read_text(encoding="utf-8")
        assert "keys:" not in html  # the placeholder was replaced
        for key in keyref.FAMILIES[family]():
            shown = key.path.replace("<", "&lt;").replace(">", "&gt;")
            assert f"<code>{shown}</code>" in html, (page, key.path)
    assert (site / "reference" / "api" / "hal" / "index.html").is_file()
