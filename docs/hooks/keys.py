"""MkDocs hook: the key reference generated from the validators, and every key a page
names checked against it.

* A page holding ``<!-- keys: scenario -->`` (or ``hardware``, ``robot``) gets, in its
  place, the table of every key that validator accepts (:mod:`paradapt.keyref`).
* Every inline code span of every page is searched for scenario and hardware keys
  (``sensors.camera_noise_m``, ``hardware.loop.cpu``, ``--set safety.hold=3``); a key no
  validator accepts fails the build, naming the page and the key.
"""

from __future__ import annotations

import re
from typing import Any

from mkdocs.exceptions import PluginError

from paradapt import keyref

PLACEHOLDER = re.compile(r"<!--\s*keys:\s*(\w+)\s*-->")
#: the scenario's sections (every dotted scenario key's first part): a code span naming
#: ``<section>.<key>`` is checked
SCENARIO_SECTIONS = sorted({k.path.split(".")[0] for k in keyref.scenario_keys() if "." in k.path}
                           - {"hardware"})
_SECTIONS_RE = "|".join(SCENARIO_SECTIONS)
MENTION = re.compile(r"(?<![\w./<-])((?:" + _SECTIONS_RE + r"|hardware)(?:\.[A-Za-z_]\w*|\[\d*\])+)")
CODE_SPAN = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
_cache: dict[str, list[keyref.Key]] = {}


def _keys(family: str) -> list[keyref.Key]:
    if family not in _cache:
        _cache[family] = keyref.FAMILIES[family]()
    return _cache[family]


def unknown_keys(markdown: str) -> list[str]:
    """The scenario and hardware keys named in ``markdown``'s code spans that no
    validator accepts."""
    bad = []
    for span in CODE_SPAN.findall(markdown):
        for key in MENTION.findall(span):
            family = "hardware" if key.startswith("hardware.") else "scenario"
            if not keyref.is_documented(key, _keys(family)) and key not in bad:
                bad.append(key)
    return bad


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    def table(m: re.Match[str]) -> str:
        family = m.group(1)
        if family not in keyref.FAMILIES:
            raise PluginError(f"{page.file.src_uri}: unknown key family {family!r}; "
                              f"known: {sorted(keyref.FAMILIES)}")
        return keyref.markdown_table(_keys(family))

    bad = unknown_keys(markdown)
    if bad:
        raise PluginError(f"{page.file.src_uri}: names key(s) no validator accepts: "
                          f"{', '.join(bad)} (see paradapt/keyref.py)")
    return PLACEHOLDER.sub(table, markdown)
