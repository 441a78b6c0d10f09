"""The keys every input file accepts, read from the validators' own tables.

The documentation's key reference (``docs/reference/*-keys.md``) is generated from this
module when the site is built (``docs/hooks/keyref.py``), so there is one source of truth:
a key added to a validator appears in the docs, and a page that names a key no validator
accepts fails the build.

Where each column comes from:

* **the key**: the validator's own tables — :data:`paradapt.scenario.RANGES`, ``CHOICES``,
  ``SECTION_DEFAULTS``, the fields of :class:`paradapt.scenario.Scenario`;
  :data:`hal.config.SECTIONS`; the key sets of :mod:`hal.cia402_config`;
  :data:`paradapt.robotfile.SECTIONS`; the trajectory parameters of
  :data:`control.trajectories.PARAMS`;
* **allowed**: the validator's range table where it has one, else the validator itself,
  asked with a value of the wrong type: the "allowed: …" part of its refusal is the
  allowed range (so the docs cannot disagree with the check);
* **example** and **meaning**: the shipped example file's value and the comment on its
  line (``paradapt/scenarios/kamal.yaml``, ``deploy/kamal-lab.yaml``,
  ``deploy/kamal-lab-cia402.yaml``, the annotated example in
  :mod:`paradapt.robotfile`'s docstring).

Keys whose name is free (a robot's parameter under ``initial_error``, a preset under
``gain_presets``) are written with a placeholder in angle brackets:
``initial_error.<parameter>``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

#: the repository's top directory (the example files are read from there)
ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Key:
    """One accepted key of an input file.

    Attributes:
        path: dotted path; ``[]`` marks a list's entries, ``<name>`` a free name.
        allowed: what the validator accepts (range and unit, choices, type).
        example: the value in the shipped example file ('' when it has none).
        meaning: what the key sets (the example file's comment, or the unit).
    """

    path: str
    allowed: str
    example: str = ""
    meaning: str = ""


# --------------------------------------------------------------------------- comments


def annotated(text: str) -> dict[str, tuple[str, str]]:
    """``path -> (value text, comment)`` of a block-style YAML text with end-of-line comments.

    A comment-only line whose ``#`` stands in the column of the previous line's comment
    continues that comment. List entries are ``[]`` in the path; the first entry that
    gives a key wins (later entries repeat it).
    """
    out: dict[str, tuple[str, str]] = {}
    stack: list[tuple[int, str]] = []
    last: str | None = None
    last_col = -1
    for raw in text.splitlines():
        line = raw.rstrip()
        body = line.lstrip()
        if not body:
            last = None
            continue
        indent = len(line) - len(body)
        if body.startswith("#"):
            if last is not None and indent == last_col:
                value, comment = out[last]
                out[last] = (value, f"{comment} {body[1:].strip()}".strip())
            else:
                last = None
            continue
        if body.startswith("- "):
            while stack and stack[-1][0] >= indent:
                stack.pop()
            parent = stack[-1][1] if stack else ""
            stack.append((indent, f"{parent}[]"))
            body = body[2:].lstrip()
            indent += 2
        m = re.match(r"([A-Za-z_][\w]*):(?:\s+(.*))?$", body)
        if m is None:
            last = None
            continue
        key, rest = m.group(1), m.group(2) or ""
        value, comment = rest, ""
        hit = re.search(r"(^|\s)#\s?", rest)
        if hit is not None:
            value, comment = rest[: hit.start()].strip(), rest[hit.end():].strip()
            colon = line.index(key + ":") + len(key) + 1
            last_col = line.index("#", colon)
        while stack and stack[-1][0] >= indent:
            stack.pop()
        parent = stack[-1][1] if stack else ""
        path = f"{parent}.{key}" if parent else key
        if path not in out:
            out[path] = (value, comment.removeprefix("MEASURE:").strip())
        last = path if hit is not None else None
        if not value:
            stack.append((indent, path))
    return out


def _read(rel: str) -> str:
    try:
        return (ROOT / rel).read_text(encoding="utf-8")
    except OSError:
        return ""


# --------------------------------------------------------------------------- scenario


#: what the validators check in the scenario's sections whose keys are free names
_FREE_SCENARIO = {
    "initial_error.<parameter>": ("a number in [-0.5, 0.5]",
                                  "initial estimate = true value × (1 + this), per robot "
                                  "parameter (``paradapt describe`` lists a robot's)"),
    "gain_presets.<preset>": ("a mapping of controller -> gains",
                              "a named set of gains, chosen with ``gains`` or ``--gains``"),
    "gain_presets.<preset>.<controller>": ("a mapping with exactly the six gain keys",
                                           "the gains of one controller in that preset"),
    "hardware": ("a mapping, or absent", "kept with the scenario as given; the hardware "
                 "itself is configured with ``--config`` (see the hardware keys)"),
    "disturbance": ("absent, or a mapping {t_s, wrench}", "described robots on the sim "
                    "backend: an external wrench on the simulated plant"),
    "disturbance.t_s": ("a number >= 0, s, within the run", "when the wrench starts"),
    "disturbance.wrench": ("n finite numbers, N and N·m", "the wrench, one entry per task axis"),
}
_GAIN_MEANING = {"K1": "K1, one entry per task axis", "K2": "K2, one entry per task axis",
                 "delta": "δ, the observer (8)'s bandwidth, 1/s", "rho": "ρ of s = ν + ρ tanh X̃",
                 "Gamma": "Γ, dynamic adaptation gains, one per dynamic parameter",
                 "gamma_k": "γ_k, kinematic adaptation gains, one per kinematic parameter"}


def scenario_keys() -> list[Key]:
    """Every key :func:`paradapt.scenario.validate` accepts, in file order."""
    from control import trajectories
    from paradapt import scenario as sc

    notes = annotated(_read("paradapt/scenarios/kamal.yaml"))
    sections = {f.name for f in fields(sc.Scenario) if _is_section(f.type)}
    out: list[Key] = []

    def add(path: str, allowed: str, meaning: str = "") -> None:
        example, comment = notes.get(path, ("", ""))
        out.append(Key(path, allowed, example, comment or meaning))

    def flat(prefix: str, d: dict[str, Any]) -> list[str]:
        """A section's keys, its sub-sections' keys below them (an empty mapping is a
        free one: its key only)."""
        keys: list[str] = []
        for k, v in d.items():
            keys.append(f"{prefix}.{k}")
            if isinstance(v, dict) and v:
                keys += flat(f"{prefix}.{k}", v)
        return keys

    nested: dict[str, list[str]] = {}
    for path in [*sc.RANGES, *sc.CHOICES, *[p for s, d in sc.SECTION_DEFAULTS.items()
                                           for p in flat(s, d)],
                 *[f"safety.{k}" for k in sc.SAFETY_DEFAULTS],
                 *[f"sensors.{k}" for k in getattr(sc, "SENSOR_DEFAULTS", {})], *sc.FREE_KEYS]:
        if "." in path:
            sec, _, _ = path.partition(".")
            if path not in nested.setdefault(sec, []):
                nested[sec].append(path)
    for f in fields(sc.Scenario):
        name = f.name
        if name in sections:
            add(name, "a section" if name not in sc.FREE_SECTIONS else
                _FREE_SCENARIO.get(name, ("a section", ""))[0],
                _FREE_SCENARIO.get(name, ("", ""))[1])
        else:
            add(name, _scenario_allowed(name))
        for path in nested.get(name, []):
            add(path, _scenario_allowed(path))
        if name == "trajectory":
            for kind, params in trajectories.PARAMS.items():
                for p in params:
                    need = "required" if p in trajectories.REQUIRED.get(kind, ()) else "optional"
                    add(f"trajectory.{p}", f"with kind {kind} ({need})",
                        trajectories.PARAM_MEANINGS.get(p, ""))
        if name in ("initial_error", "disturbance"):
            for path, (allowed, meaning) in _FREE_SCENARIO.items():
                if path.startswith(name + "."):
                    add(path, allowed, meaning)
        if name == "gain_presets":
            for path in ("gain_presets.<preset>", "gain_presets.<preset>.<controller>"):
                add(path, *_FREE_SCENARIO[path])
            for g in sc.GAIN_KEYS:
                add(f"gain_presets.<preset>.<controller>.{g}", _gain_allowed(g), _GAIN_MEANING.get(g, ""))
    # trajectory parameters shared by kinds appear once
    seen: dict[str, Key] = {}
    for k in out:
        if k.path in seen and k.path.startswith("trajectory."):
            prev = seen[k.path]
            seen[k.path] = Key(k.path, f"{prev.allowed}; {k.allowed}", prev.example, prev.meaning)
        else:
            seen.setdefault(k.path, k)
    return list(seen.values())


def _is_section(tp: Any) -> bool:
    return "dict" in str(tp)


def _scenario_allowed(path: str) -> str:
    from paradapt import scenario as sc

    if path in sc.RANGES:
        lo, hi, unit = sc.RANGES[path]
        if unit == "integer" or path.endswith(("_ppr", "_cycles")):
            return f"an integer in [{lo:g}, {hi:g}] {'' if unit == 'integer' else unit}".strip()
        return f"[{lo:g}, {hi:g}] {unit}"
    if path in sc.CHOICES:
        extra = " or a robot description file (*.yaml)" if path == "robot" else ""
        return ", ".join(sc.CHOICES[path]) + extra
    sec, _, key = path.partition(".")
    default = sc.SECTION_DEFAULTS.get(sec, {}).get(
        key, sc.SAFETY_DEFAULTS.get(key) if sec == "safety" else None)
    if isinstance(default, bool):
        return "true or false"
    if path == "gains":
        return "a preset under gain_presets"
    if path == "safety.infeasible_cycles":
        return "an integer in [0, 1000000] cycles (0: off)"
    return "see paradapt/scenario.py"


def _gain_allowed(g: str) -> str:
    if g in ("K1", "K2"):
        return "> 0: a number or a list, one per task axis"
    if g == "delta":
        return "> 0, 1/s"
    return ">= 0: a number or a list"


# --------------------------------------------------------------------------- hardware


def _probe(check: Any, build: Any) -> str:
    """The "allowed: …" part of the validator's refusal of a wrong-typed value.

    ``build(value)`` makes the input that puts ``value`` at the key, ``check`` validates
    it. A string is tried first (wrong for numbers, flags, sections), then a list (wrong
    for names).
    """
    from hal.config import HardwareConfigError

    for probe in ("\x00?", ["\x00?"]):
        try:
            check(build(probe))
        except HardwareConfigError as exc:
            text = str(exc)
            if "allowed:" in text:
                return text.rsplit("allowed:", 1)[1].strip()
            if "allowed in" in text:
                return "a known key"
            return text
        except Exception as exc:  # noqa: BLE001 - a probe that breaks the check documents nothing
            return f"see the validator ({type(exc).__name__})"
    return "any value"


def _nest(path: str, value: Any) -> Any:
    """The mapping that holds ``value`` at ``path`` (``[]``: a one-entry list)."""
    parts = re.split(r"\.", path)
    node: Any = value
    for part in reversed(parts):
        if part.endswith("[]"):
            node = {part[:-2]: [node]}
        else:
            node = {part: node}
    return node


def hardware_keys() -> list[Key]:
    """Every key of a hardware file (``--config``) that :func:`hal.config.parse_config`,
    :func:`hal.cia402_config.parse_cia402` and :func:`hal.odrive_config.parse_odrive`
    accept."""
    from hal import cia402_config, odrive_config
    from hal import config as hc

    notes = {**annotated(_read("deploy/kamal-lab.yaml")),
             **{k: v for k, v in annotated(_read("deploy/kamal-lab-cia402.yaml")).items()
                if k.startswith("hardware.cia402")}}
    out: list[Key] = []
    for section, keys in hc.SECTIONS.items():
        for key in sorted(keys, key=lambda k: _order(notes, f"{section}.{k}" if section else k)):
            path = f"{section}.{key}" if section else key
            if path == "hardware.cia402":
                allowed = "a mapping (the CiA 402 drives; below)"
            elif path == "hardware.odrive":
                allowed = "a mapping (the ODrive axes; below)"
            elif section == "robot.frame":
                allowed = _probe(hc.parse_config, lambda v: {"robot": {"frame": {"c_m": v}}})
            else:
                allowed = _probe(hc.parse_config, lambda v, p=path: _nest(p, v))
            allowed = _GENERAL.get(path, allowed)
            example, comment = notes.get(path, ("", ""))
            out.append(Key(path, allowed, example, comment))
    parsers = {"hardware.cia402": lambda raw: cia402_config.parse_cia402(raw, 1),
               "hardware.odrive": lambda raw: odrive_config.parse_odrive(raw, 1)}
    for section, keys in (("hardware.cia402", cia402_config._KEYS),
                          ("hardware.cia402.drives[]", cia402_config._DRIVE_KEYS),
                          ("hardware.odrive", odrive_config._KEYS),
                          ("hardware.odrive.drives[]", odrive_config._DRIVE_KEYS)):
        parse = parsers[section.removesuffix(".drives[]")]
        for key in sorted(keys, key=lambda k: _order(notes, f"{section}.{k}")):  # noqa: B023
            path = f"{section}.{key}"
            if section.endswith("[]"):
                def build(v: Any, k: str = key) -> Any:
                    return {"drives": [{k: v}]}
            else:
                def build(v: Any, k: str = key) -> Any:
                    return {k: v}
            allowed = _GENERAL.get(path) or _probe(parse, build)  # noqa: B023
            example, comment = notes.get(path, ("", ""))
            out.append(Key(path, allowed, example, comment))
    return out


#: ranges the validator computes from the machine or the entry's position, said generally
_GENERAL = {
    "hardware.loop.cpu": "an integer in [0, number of CPUs - 1], or null",
    "robot.drives[].node_id": "an integer: the entry's position + 1 (1, 2, 3, ...)",
    "hardware.cia402.drives": "a list of one entry per entry of robot.drives",
    "hardware.odrive.drives": "a list of one entry per entry of robot.drives",
}


def _order(notes: dict[str, tuple[str, str]], path: str) -> tuple[int, str]:
    keys = list(notes)
    return (keys.index(path) if path in keys else len(keys), path)


# --------------------------------------------------------------------------- robot file


def robot_file_keys() -> list[Key]:
    """Every key of a cable-robot description that
    :func:`paradapt.robotfile.parse_description` accepts."""
    from paradapt import robotfile as rf

    notes = annotated(_example_block(rf.__doc__ or ""))
    out: list[Key] = []
    for section, keys in rf.SECTIONS.items():
        if "<" in section:  # an entry under a free name: the entry itself is a key too
            out.append(Key(section, "a number (the nominal value, m) or a mapping (below)",
                           "", "one uncertain parameter, adapted"))
        for key in sorted(keys, key=lambda k: _order(notes, f"{section}.{k}" if section else k)):  # noqa: B023
            path = f"{section}.{key}" if section else key
            example, comment = notes.get(path, ("", ""))
            if path in rf.SECTIONS or f"{path}[]" in rf.SECTIONS:
                allowed = "a non-empty list (its entries below)" if f"{path}[]" in rf.SECTIONS \
                    else "a section (its keys below)"
            elif path == "parameters":
                allowed = "a mapping: name -> {nominal, true} or a number"
            else:
                allowed = re.sub(r"a list of (\d+) entries", r"a list of \1 entries (in the planar "
                                 r"example; by kind)", _probe_robot(path))
            out.append(Key(path, allowed, example, comment))
    return out


def _probe_robot(path: str) -> str:
    """What :func:`paradapt.robotfile.parse_description` allows at ``path``: the shipped
    planar (or, for spatial-only keys, spatial) example with a wrong-typed value there."""
    import yaml

    from paradapt import robotfile as rf

    spatial = path in ("home_orientation_rad",)
    base = yaml.safe_load(_read("paradapt/robots/spatial8.yaml" if spatial
                                else "paradapt/robots/planar4.yaml")) or {}
    if path in ("notes", "true_mass_kg") or "<" in path.split(".")[0]:
        pass
    for probe in ("\x00?", ["\x00?"]):
        data = yaml.safe_load(yaml.safe_dump(base))
        node: Any = data
        parts = path.replace("[]", ".0").split(".")
        if parts[0] == "parameters":
            data["parameters"] = {"p": {"nominal": 0.0}}
            data["cables"][0]["anchor"][0] = "p"
            node, parts = data["parameters"], ["p", *parts[2:]]
        try:
            for part in parts[:-1]:
                node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
            if isinstance(node, list):
                node[int(parts[-1])] = probe
            else:
                node[parts[-1]] = probe
            rf.parse_description(yaml.safe_dump(data), "x")
        except rf.RobotFileError as exc:
            text = str(exc).split(": ", 1)[-1]
            for marker in ("allowed:", "allowed", "must be", "must map"):
                if marker in text:
                    return text.split(marker, 1)[1].strip()
            return text
        except (KeyError, IndexError, TypeError, ValueError):
            return "see paradapt/robotfile.py"
    return "any value (text)"


def _example_block(doc: str) -> str:
    """The indented example after the first ``::`` of a docstring."""
    head, sep, rest = doc.partition("::\n")
    if not sep:
        return ""
    lines = []
    for line in rest.splitlines():
        if line.strip() and not line.startswith(" "):
            break
        lines.append(line)
    return "\n".join(lines)



# --------------------------------------------------------------------------- pages


FAMILIES = {
    "scenario": scenario_keys,
    "hardware": hardware_keys,
    "robot": robot_file_keys,
}


def markdown_table(keys: list[Key]) -> str:
    """The keys as a Markdown table (key, allowed, example, meaning)."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    rows = ["| key | allowed | example | meaning |", "|---|---|---|---|"]
    for k in keys:
        example = f"`{cell(k.example)}`" if k.example else ""
        rows.append(f"| `{cell(k.path)}` | {cell(k.allowed)} | {example} | {cell(k.meaning)} |")
    return "\n".join(rows)


def key_pattern(path: str) -> re.Pattern[str]:
    """A regular expression matching the concrete keys of ``path`` (``<name>`` and ``[]``
    match any name and any index)."""
    parts = []
    for token in re.split(r"(<[^>]+>|\[\])", path):
        if token == "[]":
            parts.append(r"(\[\d*\])?")
        elif token.startswith("<"):
            parts.append(r"[\w-]+")
        else:
            parts.append(re.escape(token))
    return re.compile("".join(parts) + r"$")


def is_documented(key: str, keys: list[Key]) -> bool:
    """True when the concrete ``key`` (``robot.drives[0].node_id``, ``initial_error.c``)
    is one of ``keys``."""
    return any(key_pattern(k.path).match(key) for k in keys)
