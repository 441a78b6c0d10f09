"""Well-formed inputs that used to fail only after a command had created its outputs, or
that reached further than the files named: each is refused (exit 2, the problem named)
in a read-only working directory left exactly as it was, under the bounded worker of
tests/cli/_bounded.py. Also: described robots through run, sweep and plot, and robots
with many cables described, checked and run in bounded memory or refused up front.
"""

from __future__ import annotations

import json
import math
import os
import socket
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.cli._bounded import DATA, REPO, Worker, refused

CIA402_LAB = REPO / "deploy" / "kamal-lab-cia402.yaml"
PLANAR4 = REPO / "paradapt" / "robots" / "planar4.yaml"
FAST = ["--quiet", "--no-plots"]


def _inputs(tmp_path: Path) -> Path:
    d = tmp_path / "in"
    d.mkdir(exist_ok=True)
    return d


# ------------------------------------------------------------------ sweep and tune


def test_sweep_engine_and_out_are_checked_before_out_exists(worker: Worker, tmp_path: Path) -> None:
    spec = _inputs(tmp_path) / "s.yaml"
    spec.write_text("base: {robot: kamal, set: {duration_s: 0.05}}\naxes:\n  seed: [1, 2]\n")
    refused(worker, tmp_path, ["sweep", str(spec), "--engine", "ray", "--address", "bogus"],
            "--address 'bogus': not a Ray address; allowed: auto, ray://HOST:PORT or HOST:PORT")
    refused(worker, tmp_path, ["sweep", str(spec), "--engine", "ray", "--address",
                               "ray://127.0.0.1:99999"], "not a Ray address")
    refused(worker, tmp_path, ["sweep", str(spec), "--out", "/proc/paradapt-sweep", *FAST],
            "--out '/proc/paradapt-sweep': cannot write in '/proc'")
    refused(worker, tmp_path, ["tune", str(spec), "--out", "/proc/paradapt-tune", "--quiet"],
            "--out '/proc/paradapt-tune': cannot write in '/proc'")
    refused(worker, tmp_path, ["sweep", str(spec), "--address", "auto"],
            "--address applies to --engine ray")


@pytest.mark.parametrize("edit,words", [
    ({"objective": {"quantile": "high"}}, "objective.quantile='high': expected a finite number"),
    ({"start": ["default"]}, "start=['default']: no preset with theorem1 gains"),
    ({"controller": {"a": 1}}, "controller={'a': 1} not allowed"),
    ({"objective": {"fault_value": -1.0}}, "must be >= 0"),
    ({"compare": "paper"}, "compare='paper': a list of preset names"),
])
def test_tune_spec_fields_are_typed(worker: Worker, tmp_path: Path, edit: dict,
                                    words: str) -> None:
    data = yaml.safe_load((REPO / "examples" / "kamal_robustness" / "tune.yaml").read_text())
    data.update(edit)
    spec = _inputs(tmp_path) / "t.yaml"
    spec.write_text(yaml.safe_dump(data))
    refused(worker, tmp_path, ["tune", str(spec), "--quiet"], words)


# ------------------------------------------------------------------ hardware files


def _cia402_lab(tmp_path: Path, eds: Path) -> Path:
    data = yaml.safe_load(CIA402_LAB.read_text())
    data["hardware"]["cia402"]["drives"][0]["eds"] = str(eds)
    p = _inputs(tmp_path) / "lab.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _bad_eds(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    from hal.cia402_config import generic_eds_path

    d = _inputs(tmp_path)
    good = Path(generic_eds_path()).read_text(encoding="latin-1")
    files = {"empty": (b"", "the file is empty"),
             "binary": (b"\x7fELF\x02\x01\x01\x00" * 64, "is a binary file (NUL byte"),
             # cut inside a section header (a file that ended mid-write)
             "truncated": (good[: good.index("[6041]") + 3].encode("latin-1"),
                           "not a readable EDS/DCF"),
             "not-an-eds": (b"[Section]\nkey=value\n", "describes no 0x1018")}
    out = {}
    for name, (raw, words) in files.items():
        p = d / f"{name}.eds"
        p.write_bytes(raw)
        out[name] = (p, words)
    return out


def test_bad_eds_files_are_refused_before_the_run_directory(worker: Worker,
                                                            tmp_path: Path) -> None:
    for eds, words in _bad_eds(tmp_path).values():
        lab = _cia402_lab(tmp_path, eds)
        refused(worker, tmp_path, ["run", "--config", str(lab), "--interface", "virtual",
                                   "--duration", "0.05", *FAST], "drives[0].eds", words)
        refused(worker, tmp_path, ["home", "--config", str(lab), "--interface", "virtual"],
                words)  # was exit 3, after the drives were configured
    # doctor: the same validator's message, a failed check (exit 1), never "a bug"
    rep = worker.run(["doctor", "--config", str(lab)], tmp_path)
    assert rep["rc"] == 1, rep
    assert words in rep["out"], rep["out"]
    assert "report this as a paradapt bug" not in rep["out"]


def test_an_unwritable_can_log_is_refused_before_the_run(worker: Worker, tmp_path: Path) -> None:
    for path, words in (("/proc/paradapt.canlog", "cannot write in '/proc'"),
                        (str(tmp_path / "in"), "is a directory")):
        _inputs(tmp_path)
        refused(worker, tmp_path, ["run", "--backend", "can", "--interface", "virtual",
                                   "--duration", "0.05", "--can-log", path, *FAST],
                f"--can-log {path!r}", words)
    fifo = _inputs(tmp_path) / "frames.fifo"
    os.mkfifo(fifo)
    refused(worker, tmp_path, ["home", "--backend", "can", "--can-log", str(fifo)],
            "not a regular file")


# ------------------------------------------------------------------ calibration, caspr, outputs


def _calibration(tmp_path: Path, name: str, **change: object) -> Path:
    from sim_backend.camera import SimStereoRig
    from vision.calibration import save

    calib = SimStereoRig().truth.calibration()
    for key, value in change.items():
        setattr(calib, key, value)
    p = _inputs(tmp_path) / name
    save(p, calib)
    return p


def test_calibration_values_and_outputs_are_checked_before_writing(worker: Worker,
                                                                   tmp_path: Path) -> None:
    good = _calibration(tmp_path, "good.yaml")
    k = np.array([[0.0, 0, 640], [0, 0.0, 360], [0, 0, 1]])
    zero = _calibration(tmp_path, "zero-focal.yaml", K1=k)
    refused(worker, tmp_path, ["calibrate", "--from", str(zero), "--out", "c.yaml"],
            "left focal lengths fx=0, fy=0 px; allowed [1, 1e+06] px")
    for size, words in (((-640, 480), "image size (-640, 480) invalid"),
                        ((8, 480), "image size 8x480 px; allowed [16, 16384] px per side")):
        bad = _calibration(tmp_path, f"size{size[0]}.yaml", image_size=size)
        refused(worker, tmp_path, ["calibrate", "--from", str(bad), "--out", "c.yaml"], words)
    refused(worker, tmp_path, ["calibrate", "--from", str(good), "--image-size", "99999x480",
                               "--out", "c.yaml"], "--image-size '99999x480'")
    # --out would be written before a failing --json: both are checked first
    out = tmp_path / "cwd" / "c.yaml"
    refused(worker, tmp_path, ["calibrate", "--from", str(good), "--out", "c.yaml", "--json",
                               "/proc/paradapt.json"], "--json")
    assert not out.exists()
    refused(worker, tmp_path, ["calibrate", "--from", str(good), "--out", str(good)],
            "is also an input file")


def test_import_caspr_reads_only_the_files_named(worker: Worker, tmp_path: Path) -> None:
    d = _inputs(tmp_path)
    bodies, cables = DATA / "box8_bodies.xml", DATA / "box8_cables.xml"
    for url in ("file://" + str(bodies), "http://127.0.0.1:9/bodies.xml"):
        refused(worker, tmp_path, ["import-caspr", url, str(cables), "--out", "r.yaml"],
                "a URL; import-caspr reads local files only")
    refused(worker, tmp_path, ["import-caspr", str(d / "missing.xml"), str(cables), "--out",
                               "r.yaml"], "cannot read it (No such file or directory)")
    refused(worker, tmp_path, ["import-caspr", str(bodies), str(cables), "--out", str(bodies)],
            "is also an input file")
    # a document type naming an external DTD on a listening socket and on a FIFO: neither
    # is opened (a fetch would connect, an open of the FIFO would hang until the alarm)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    server.setblocking(False)
    port = server.getsockname()[1]
    fifo = d / "dtd.fifo"
    os.mkfifo(fifo)
    text = bodies.read_text()
    for system in (f"http://127.0.0.1:{port}/bodies.dtd", str(fifo)):
        with_dtd = d / "with_dtd.xml"
        with_dtd.write_text(text.replace("<bodies_system>", f'<!DOCTYPE bodies_system SYSTEM '
                                         f'"{system}">\n<bodies_system>', 1))
        rep = worker.run(["import-caspr", str(with_dtd), str(cables), "--out",
                          str(d / "r.yaml")], tmp_path)
        assert rep["rc"] == 0, rep
        (d / "r.yaml").unlink()
    with pytest.raises(BlockingIOError):
        server.accept()  # nobody connected
    server.close()
    # an external entity naming a local file is refused, not read
    ext = d / "ext.xml"
    ext.write_text(text.replace("<bodies_system>", '<!DOCTYPE b [<!ENTITY x SYSTEM '
                                '"/etc/passwd">]>\n<bodies_system>&x;', 1))
    refused(worker, tmp_path, ["import-caspr", str(ext), str(cables), "--out", "r.yaml"],
            "declares the entity 'x'")


def test_import_caspr_refuses_a_half_turn_home_orientation(worker: Worker,
                                                           tmp_path: Path) -> None:
    text = (DATA / "box8_bodies.xml").read_text()
    assert 'q_initial="0.05 -0.05 1.5 0.1 -0.05 0.15"' in text
    p = _inputs(tmp_path) / "half_turn.xml"
    p.write_text(text.replace('q_initial="0.05 -0.05 1.5 0.1 -0.05 0.15"',
                              f'q_initial="0.05 -0.05 1.5 {math.pi} 0 0"'))
    refused(worker, tmp_path, ["import-caspr", str(p), str(DATA / "box8_cables.xml"), "--out",
                               "r.yaml"], "a description needs a home orientation below 180°")


def test_output_directories_are_checked_first(worker: Worker, tmp_path: Path) -> None:
    f = _inputs(tmp_path) / "file"
    f.write_text("")
    refused(worker, tmp_path, ["workspace", str(PLANAR4), "--out", str(f / "ws")],
            "is a file, so the path cannot be created under it")
    refused(worker, tmp_path, ["plot", str(tmp_path / "in"), "--out", "/proc/paradapt-plots"],
            "cannot write in '/proc'")


# ------------------------------------------------------------------ robot files


@pytest.mark.parametrize("text,words", [
    ("platform:\n  mass_kg: 1.0\n  mass_kg: 9000\n", "duplicate key 'platform.mass_kg'"),
    ("platform: !!python/object:os.system {mass_kg: 1}\n", "tag 'tag:yaml.org,2002:python/"),
    ("platform: {mass_kg: 1e-300}\n", "platform.mass_kg=1e-300 out of range: allowed [0.001"),
    ("platform: " + "[" * 200 + "]" * 200 + "\n", "nested deeper than 64 levels"),
    ("platform: &p [*p]\n", "recursive"),
])
def test_robot_descriptions_are_read_strictly(worker: Worker, tmp_path: Path, text: str,
                                              words: str) -> None:
    base = PLANAR4.read_text()
    head, _, rest = base.partition("platform:")
    rest = rest.split("\ncables:", 1)[1]
    p = _inputs(tmp_path) / "robot.yaml"
    p.write_text(head + text + "cables:" + rest)
    for argv in (["describe", str(p)], ["run", "--robot", str(p), *FAST],
                 ["run", "--set", f"robot={p}", *FAST]):
        refused(worker, tmp_path, argv, words)


def test_an_exponent_without_a_dot_is_a_number(tmp_path: Path) -> None:
    from paradapt.robotfile import load_description

    p = tmp_path / "r.yaml"
    p.write_text(PLANAR4.read_text().replace("mass_kg: 1.0", "mass_kg: 1e0"))
    assert load_description(p).mass_kg == 1.0


def _ring(m: int) -> str:
    """A planar point-mass robot with ``m`` cables anchored on a circle."""
    cables = [{"name": f"c{i + 1}", "anchor": [round(math.cos(2 * math.pi * i / m), 6),
                                                round(math.sin(2 * math.pi * i / m), 6)],
               "tension_min_n": 1.0, "tension_max_n": 100.0} for i in range(m)]
    return yaml.safe_dump({"name": f"ring{m}", "kind": "xy", "gravity_m_s2": [0.0, -9.81],
                           "platform": {"mass_kg": 1.0}, "cables": cables, "home": [0.0, 0.0],
                           "workspace": {"lo": [-0.3, -0.3], "hi": [0.3, 0.3]}})


def test_more_than_a_hundred_cables_are_refused_up_front(worker: Worker, tmp_path: Path) -> None:
    p = _inputs(tmp_path) / "ring101.yaml"
    p.write_text(_ring(101))
    for argv in (["describe", str(p)], ["workspace", str(p), "--out", "ws"],
                 ["run", "--robot", str(p), *FAST]):
        refused(worker, tmp_path, argv, "line 2: 101 cables; allowed at most 100")


@pytest.mark.parametrize("m", [20, 100])
def test_many_cables_are_described_in_bounded_memory(worker: Worker, tmp_path: Path,
                                                     m: int) -> None:
    """Under the worker's 1 GiB address-space limit: the tension distribution of 18 or 98
    redundant cables (2e11 or 1e59 active sets to enumerate) by the dual method."""
    p = _inputs(tmp_path) / f"ring{m}.yaml"
    p.write_text(_ring(m))
    rep = worker.run(["describe", str(p)], tmp_path)
    assert rep["rc"] == 0, rep["err"][-2000:]
    assert f"cables: {m} on m = {m} actuators; redundancy m - n = {m - 2}" in rep["out"]
    tensions = rep["out"].split("feasible, tensions [", 1)[1].split("]", 1)[0]
    u = np.array([float(v) for v in tensions.split(",")])
    assert u.shape == (m,) and np.all((u >= 1.0) & (u <= 100.0))
    # the tensions hold the platform's weight: sum of u_i * (anchor_i - home) = m g
    th = 2 * np.pi * np.arange(m) / m
    np.testing.assert_allclose([u @ np.cos(th), u @ np.sin(th)], [0.0, 9.81], atol=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("m", [20, 100])
def test_many_cables_are_mapped_and_run_in_bounded_memory(worker: Worker, tmp_path: Path,
                                                          m: int) -> None:
    p = _inputs(tmp_path) / f"ring{m}.yaml"
    p.write_text(_ring(m))
    rep = worker.run(["workspace", str(p), "--out", str(tmp_path / "ws")], tmp_path)
    assert rep["rc"] == 0, rep["err"][-2000:]
    assert "1681 grid points" in rep["out"]
    rep = worker.run(["run", "--robot", str(p), "--duration", "0.5", "--out",
                      str(tmp_path / "run"), *FAST], tmp_path)
    assert rep["rc"] == 0, rep["err"][-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["faults"] == [] and summary["saturations"] == 0, summary


# ------------------------------------------------------------------ described robots everywhere


@pytest.mark.slow
def test_a_described_robot_through_run_and_plot(worker: Worker, tmp_path: Path) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    rep = worker.run(["run", "--robot", str(PLANAR4), "--duration", "0.1", *FAST], cwd)
    assert rep["rc"] == 0, rep["err"][-2000:]
    runs = list((cwd / "runs").iterdir())
    assert len(runs) == 1 and runs[0].name.endswith("-planar4-theorem1"), runs
    rep = worker.run(["plot", str(runs[0]), "--out", str(tmp_path / "figs")], cwd)
    assert rep["rc"] == 0, rep["err"][-2000:]
    assert any(p.suffix == ".png" for p in (tmp_path / "figs").iterdir())


@pytest.mark.slow
def test_a_sweep_over_a_described_robot_builds_its_table(worker: Worker, tmp_path: Path) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    spec = cwd / "s.yaml"
    spec.write_text(f"base:\n  robot: {PLANAR4}\n  set: {{duration_s: 0.1}}\naxes:\n"
                    "  seed: [1, 2]\nmetrics: [steady_rms_error, estimates.a1x]\n")
    rep = worker.run(["sweep", str(spec), "--out", str(tmp_path / "sw"), "--jobs", "1",
                      *FAST], cwd)
    assert rep["rc"] == 0, rep["err"][-2000:]
    table = (tmp_path / "sw" / "results.csv").read_text().splitlines()
    assert len(table) == 3 and "estimates.a1x" in table[0], table
