"""Bad inputs through the real CLI, one class at a time: the exit status, a message that
names the culprit (flag, key or file), no traceback, and nothing left behind (no run
directory, no process). Most refusals never start a run; the few that run are short.

Signals from the first millisecond are the process tests of test_signals_startup.py.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from paradapt import rundir
from paradapt.cli import main
from paradapt.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
LAB = REPO / "deploy" / "kamal-lab.yaml"
KAMAL = REPO / "paradapt" / "scenarios" / "kamal.yaml"
FAST = ["--quiet", "--no-plots"]


def _children() -> set[int]:
    """Live child processes of this test process."""
    me, out = os.getpid(), set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[1]) == me and stat[0] != "Z":
                out.add(int(d.name))
    return out


def refused(capsys: pytest.CaptureFixture[str], argv: list[str], *words: str,
            status: int = 2, left: Path | None = None) -> str:
    """Run ``paradapt argv`` in this process; assert the status, each of ``words`` in stderr,
    no traceback, no new child process and (``left``) that the path was not created."""
    before = _children()
    got = main(argv)
    out, err = capsys.readouterr()
    assert got == status, (got, err)
    for w in words:
        assert w in err, (w, err)
    assert "Traceback" not in err + out
    assert _children() <= before
    if left is not None:
        assert not left.exists(), sorted(p.name for p in left.iterdir())
    return err


def _lab(mutate: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    d = yaml.safe_load(LAB.read_text())
    if mutate:
        mutate(d)
    return d


# ------------------------------------------------------------------ run directories


def test_out_that_is_not_empty_is_refused_unless_overwrite(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    refused(capsys, ["run", "--duration", "0.02", "--out", str(out), *FAST],
            f"--out {str(out)!r} is not empty (1 entries: notes.txt)", "--overwrite")
    assert (out / "notes.txt").read_text() == "mine"  # untouched
    assert main(["run", "--duration", "0.02", "--out", str(out), "--overwrite", *FAST]) == 0
    err = capsys.readouterr().err
    assert "--overwrite: emptied" in err
    assert sorted(p.name for p in out.iterdir()) == ["log.csv", "run.json", "run.mcap",
                                                     "scenario.yaml", "summary.json"]


def test_out_that_is_a_file_or_under_one_is_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    f = tmp_path / "file"
    f.write_text("")
    refused(capsys, ["run", "--out", str(f), *FAST], f"--out {str(f)!r} is a file")
    refused(capsys, ["run", "--out", str(f / "sub"), *FAST], "is a file, so the directory "
            "cannot be created under it", left=f.with_name("sub"))
    refused(capsys, ["compare", "--out", str(f), "--no-plots", "--quiet"], f"--out {str(f)!r} is a file")


def test_out_locked_by_another_run_names_its_pid(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    out.mkdir()
    fd = os.open(out / rundir.LOCK_NAME, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    os.write(fd, b"4242\n")
    try:
        refused(capsys, ["run", "--duration", "0.02", "--out", str(out), *FAST],
                f"--out {str(out)!r} is in use by pid 4242")
        refused(capsys, ["run", "--duration", "0.02", "--out", str(out), "--overwrite", *FAST],
                "is in use by pid 4242")
    finally:
        os.close(fd)
    assert sorted(p.name for p in out.iterdir()) == [rundir.LOCK_NAME]


def test_a_stale_lock_is_removed_and_said(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    out.mkdir()
    (out / rundir.LOCK_NAME).write_text("999999\n")  # a run killed by SIGKILL: no flock
    assert main(["run", "--duration", "0.02", "--out", str(out), *FAST]) == 0
    assert "removed the stale lock of a run that did not end cleanly (pid 999999)" in (
        capsys.readouterr().err)
    assert not (out / rundir.LOCK_NAME).exists()


def test_default_names_are_unique_within_one_second(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rundir, "default_path",
                        lambda suffix="", parent=tmp_path / "runs": parent / f"20261216-120000{suffix}")
    a = rundir.claim(None, suffix="-kamal-theorem1")
    b = rundir.claim(None, suffix="-kamal-theorem1")
    try:
        assert a.path.name == "20261216-120000-kamal-theorem1"
        assert b.path.name == "20261216-120000-kamal-theorem1-2"
    finally:
        a.release()
        b.release()


@pytest.mark.slow
def test_two_runs_at_once_into_one_out(tmp_path: Path) -> None:
    """Exactly one runs; the other is refused naming the holder; the log and summary are
    the survivor's own (its seed, its row count, every row whole)."""
    out = tmp_path / "shared"
    procs = [subprocess.Popen(
        [sys.executable, "-m", "paradapt.cli", "run", "--backend", "can", "--interface",
         "virtual", "--duration", "4", "--seed", str(seed), "--out", str(out), *FAST,
         "--set", "safety.encoder_stale_cycles=200"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for seed in (11, 22)]
    errs = [p.communicate(timeout=120)[1].decode() for p in procs]
    codes = [p.returncode for p in procs]
    # the survivor runs to its end: 0, or 3 when a stall of this shared VM makes the
    # real-time run stop safely on its own (its summary then says why)
    assert 2 in codes and sorted(codes) in ([0, 2], [2, 3]), (codes, errs)
    win, lose = (1, 0) if codes[0] == 2 else (0, 1)
    assert f"is in use by pid {procs[win].pid}" in errs[lose], errs[lose]
    assert "Traceback" not in errs[lose]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == (11, 22)[win] and (summary["faults"] == []) == (codes[win] == 0)
    lines = (out / "log.csv").read_text().splitlines()
    assert len({line.count(",") for line in lines}) == 1  # no broken line
    t = [float(line.split(",", 1)[0]) for line in lines[1:]]
    # one run's rows: time only goes forward (two runs spliced would restart it), up to
    # the end of this run (a real-time run may skip overrun periods, so not every cycle)
    # (how many cycles a real-time run gets through depends on the machine: not asserted)
    assert len(t) >= 1 and all(b > a for a, b in zip(t, t[1:], strict=False)) and t[-1] < 4.1
    assert yaml.safe_load((out / "scenario.yaml").read_text())["seed"] == (11, 22)[win]


# ------------------------------------------------------------------ checked before anything


def test_controller_backend_and_robot_combinations(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    refused(capsys, ["run", "--controller", "remark1", "--backend", "can", "--interface",
                     "virtual", "--out", str(out), *FAST],
            "--controller remark1 needs a velocity sensor, which backend can does not have",
            left=out)
    refused(capsys, ["run", "--robot", "diamond", "--scenario", str(KAMAL), "--out", str(out),
                     *FAST], "--robot diamond with scenario file", "which is for robot 'kamal'",
            left=out)
    refused(capsys, ["run", "--interface", "virtual", "--out", str(out), *FAST],
            "--interface is an option of --backend can / cia402 / odrive; this run's backend is sim",
            left=out)
    refused(capsys, ["run", "--backend", "serial", "--channel", "can0", "--port", "sim",
                     "--out", str(out), *FAST], "--channel is an option of --backend can / cia402",
            left=out)


@pytest.mark.parametrize(("controllers", "words"), [
    ("theorem1,,pd", "--controllers 'theorem1,,pd': an empty entry"),
    ("", "--controllers '': an empty entry"),
    ("theorem1,lqr", "unknown controller(s) ['lqr']; allowed: theorem1, remark1"),
    ("pd,pd", "['pd'] given more than once"),
])
def test_compare_controller_lists(tmp_path: Path, capsys, controllers: str, words: str) -> None:  # noqa: ANN001
    out = tmp_path / "c"
    refused(capsys, ["compare", "--controllers", controllers, "--out", str(out), "--no-plots"],
            words, left=out)


def test_compare_checks_every_run_before_the_first(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "c"
    refused(capsys, ["compare", "--controllers", "theorem1,remark1", "--set",
                     "gain_presets.default.remark1.K1=[1, 2, 3]", "--out", str(out),
                     "--no-plots"], "gain_presets.default.remark1.K1 has 3 entries", left=out)


def test_output_files_are_checked_first(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    missing = tmp_path / "nodir" / "r.json"
    refused(capsys, ["identify", "--json", str(missing)], f"--json {str(missing)!r}: the "
            "directory", "does not exist")
    refused(capsys, ["compare", "--markdown", str(tmp_path), "--out", str(tmp_path / "c")],
            f"--markdown {str(tmp_path)!r} is a directory", left=tmp_path / "c")
    refused(capsys, ["calibrate", "--left", "x*.png", "--right", "y*.png", "--json",
                     str(tmp_path / "r.json"), "--plot", str(missing)],
            f"--plot {str(missing)!r}: the directory")
    refused(capsys, ["bench", "--json", str(missing)], "--json")
    refused(capsys, ["home", "--out", str(missing)], "--out")


# ------------------------------------------------------------------ one hardware validator


def _dump(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def _bad_hardware_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """Each bad file with a word its refusal must contain."""
    lab = LAB.read_text()
    y = lambda m: yaml.safe_dump(_lab(m))  # noqa: E731
    cut = lab[: lab.index("  drives:")]
    return {
        "empty": (_dump(tmp_path, "empty.yaml", ""), "the file is empty"),
        "scalar": (_dump(tmp_path, "scalar.yaml", "42\n"), "the top level is a int"),
        "list": (_dump(tmp_path, "list.yaml", "- hardware\n- robot\n"), "the top level is a list"),
        "truncated": (_dump(tmp_path, "cut.yaml", cut), "missing robot.drives"),
        "encoder-3": (_dump(tmp_path, "enc.yaml", y(lambda d: d["robot"].update(
            encoder_counts_per_rev=3))), "robot.encoder_counts_per_rev=3"),
        "encoder-odd": (_dump(tmp_path, "enc2.yaml", y(lambda d: d["robot"].update(
            encoder_counts_per_rev=120_002))), "a positive multiple of 4"),
        "width": (_dump(tmp_path, "w.yaml", y(lambda d: d["hardware"]["cameras"].update(
            width=-1280))), "hardware.cameras.width=-1280"),
        "width-text": (_dump(tmp_path, "w2.yaml", y(lambda d: d["hardware"]["cameras"].update(
            width="wide"))), "hardware.cameras.width='wide'"),
        "nan-mass": (_dump(tmp_path, "m.yaml", lab.replace("end_effector_mass_kg: 0.25",
                                                           "end_effector_mass_kg: .nan")),
                     "robot.end_effector_mass_kg=nan"),
        "model": (_dump(tmp_path, "model.yaml", lab.replace("model: kamal", "model: kamel")),
                  "robot.model='kamel'"),
        "current": (_dump(tmp_path, "cur.yaml", y(lambda d: d["robot"]["drives"][0].update(
            current_limit_a=9))), "robot.drives[0].current_limit_a=9"),
        "duplicate": (_dump(tmp_path, "dup.yaml", lab.replace("  rate_hz: 1000",
                                                              "  rate_hz: 1000\n  rate_hz: 500")),
                      "duplicate key 'rate_hz'"),
        "rate-text": (_dump(tmp_path, "rate.yaml", lab.replace("  rate_hz: 1000",
                                                               '  rate_hz: "1000"')),
                      "hardware.rate_hz='1000'"),
        "latin-1": (_dump(tmp_path, "latin.yaml", lab.replace("N·m/A", "N*m/A").encode(
            "utf-8").replace(b"# MEASURE", b"# MESUR\xe9", 1)), "is not UTF-8 text (byte 0xe9"),
        "binary": (_dump(tmp_path, "bin.yaml", b"\x7fELF\x02\x01\x01\x00\x00"), "is a binary file"),
        "directory": (tmp_path, "is a directory"),
    }


def test_doctor_and_run_accept_and_refuse_the_same_files(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    files = _bad_hardware_files(tmp_path)
    for name, (path, word) in files.items():
        out = tmp_path / f"run-{name}"
        refused(capsys, ["doctor", "--config", str(path)], word, str(path))
        refused(capsys, ["run", "--config", str(path), "--interface", "virtual", "--duration",
                         "0.02", "--out", str(out), *FAST], word, str(path), left=out)
    # and the good file: both accept it (the doctor may find the machine lacking: 0 or 1);
    # the run in lockstep, so that a stalled machine cannot turn acceptance into a stale-feedback
    # fault (the real-time path has its own tests, with the stall policy of tests/hal/_rt.py)
    assert main(["doctor", "--config", str(LAB)]) in (0, 1)
    assert main(["run", "--config", str(LAB), "--interface", "virtual", "--lockstep",
                 "--duration", "0.05", "--out", str(tmp_path / "good"), *FAST]) == 0
    capsys.readouterr()


def test_a_config_with_the_sim_backend_is_validated_and_refused_as_unused(tmp_path: Path,
                                                                         capsys) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    bad = _bad_hardware_files(tmp_path)["encoder-3"][0]
    refused(capsys, ["run", "--backend", "sim", "--config", str(bad), "--out", str(out), *FAST],
            "robot.encoder_counts_per_rev=3", left=out)
    refused(capsys, ["run", "--backend", "sim", "--config", str(LAB), "--out", str(out), *FAST],
            "backend sim uses none", left=out)
    simfile = _dump(tmp_path, "sim.yaml", LAB.read_text().replace("backend: can", "backend: sim"))
    refused(capsys, ["run", "--config", str(simfile), "--out", str(out), *FAST],
            "backend sim uses none", left=out)


# ------------------------------------------------------------------ files not what they claim


def test_scenario_files_that_are_not_what_they_claim(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    text = KAMAL.read_text()
    cases = {
        "latin.yaml": (text.encode().replace(b"# shipped", b"# livr\xe9", 1) + b"# \xe9\n",
                       "is not UTF-8 text"),
        "bin.yaml": (b"\x89PNG\r\n\x1a\n\x00\x00", "is a binary file"),
        "dup.yaml": (text.replace("seed: 0", "seed: 0\nseed: 1"), "duplicate key 'seed'"),
        "str.yaml": (text.replace("rate_hz: 1000.0", 'rate_hz: "1000"'),
                     "rate_hz='1000' must be a finite number"),
        "empty.yaml": ("", "the file is empty"),
        "list.yaml": ("- 1\n- 2\n", "the top level is a list"),
    }
    for name, (content, word) in cases.items():
        p = _dump(tmp_path, name, content)
        out = tmp_path / f"o-{name}"
        refused(capsys, ["run", "--scenario", str(p), "--out", str(out), *FAST], word, str(p),
                left=out)


def test_numbers_read_the_same_from_a_file_and_from_set(tmp_path: Path) -> None:
    p = _dump(tmp_path, "e.yaml", KAMAL.read_text().replace("rate_hz: 1000.0", "rate_hz: 1e3")
              .replace("camera_noise_m: 1.0e-4", "camera_noise_m: 2e-4"))
    from_file = load_scenario(path=p)
    from_set = load_scenario(overrides=["rate_hz=1e3", "sensors.camera_noise_m=2e-4"])
    assert from_file.rate_hz == from_set.rate_hz == 1000.0
    assert from_file.sensors["camera_noise_m"] == from_set.sensors["camera_noise_m"] == 2e-4


# ------------------------------------------------------------------ degenerate runs


@pytest.mark.parametrize(("argv", "words"), [
    (["--duration", "0.01", "--set", "rate_hz=10", "--set", "sensors.camera_rate_hz=10",
      "--set", "safety.camera_stale_s=0.5"], "gives 0 control cycles; allowed: duration_s >= 0.05 s"),
    (["--duration", "86400"], "is 86400000 control cycles; allowed: at most 1800000"),
    (["--duration", "1e5"], "duration_s=100000.0 out of range: allowed [0.01, 86400] s"),
    (["--set", "safety.camera_stale_s=0.01"], "safety.camera_stale_s=0.01 s trips between two "
     "healthy camera frames"),
    (["--set", "safety.camera_stale_s=0.012", "--set", "sensors.camera_latency_s=0.004"],
     "allowed: camera_stale_s > 0.014 s"),
])
def test_degenerate_runs_are_refused(tmp_path: Path, capsys, argv: list[str], words: str) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    refused(capsys, ["run", *argv, "--out", str(out), *FAST], words, left=out)


# ------------------------------------------------------------------ errors after the work


def test_a_full_disk_keeps_the_computed_results(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    got = main(["identify", "--robot", "kamal", "--samples", "20", "--json", "/dev/full"])
    out, err = capsys.readouterr()
    assert got == 3 and "FAULT --json '/dev/full': cannot write it (No space left on device)" in err
    assert "robot: kamal" in out and "Traceback" not in err  # the report itself is printed
    c = tmp_path / "c"
    got = main(["compare", "--controllers", "pd", "--duration", "0.05", "--out", str(c),
                "--markdown", "/dev/full", "--no-plots", "--quiet"])
    out, err = capsys.readouterr()
    assert got == 3 and "FAULT cannot write /dev/full (No space left on device)" in err
    rescued = Path(err.split("written to ")[1].split(" instead")[0])
    assert rescued.read_text() == (c / "table.md").read_text() and "| pd |" in out
    rescued.unlink()


def test_a_summary_that_cannot_be_written_is_rescued(tmp_path: Path, capsys,  # noqa: ANN001
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    real = Path.write_text

    def full(self: Path, text: str, *a: Any, **k: Any) -> int:
        if self.name == "summary.json":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, text, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "o"
    got = main(["run", "--duration", "0.05", "--out", str(out), *FAST])
    _, err = capsys.readouterr()
    assert got == 3, err
    assert f"FAULT cannot write {out / 'summary.json'}: No space left on device" in err
    rescued = Path(err.split("the summary was written to ")[1].split(" instead")[0])
    summary = json.loads(rescued.read_text())
    assert summary["duration_s"] == 0.05 and len(summary["rms_error"]) == 2
    assert not (out / rundir.LOCK_NAME).exists() and "Traceback" not in err
    rescued.unlink()


def test_hardware_that_cannot_be_opened(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from sim_backend.camera import SimStereoRig
    from vision.calibration import save

    calib = tmp_path / "stereo.yaml"
    save(calib, SimStereoRig().truth.calibration())
    can = _dump(tmp_path, "can.yaml", yaml.safe_dump(_lab(
        lambda d: d["hardware"].update(calibration=str(calib)))))
    ser = _dump(tmp_path, "ser.yaml", yaml.safe_dump(_lab(lambda d: (
        d["hardware"].update(calibration=str(calib), backend="serial"),
        d["hardware"]["serial"].update(port=str(tmp_path / "ttyNONE"))))))
    out = tmp_path / "o"
    refused(capsys, ["run", "--config", str(can), "--duration", "0.05", "--out", str(out), *FAST],
            "cannot open the can backend's devices: cannot open CAN interface 'socketcan' "
            "channel 'can0'", left=out)
    refused(capsys, ["run", "--config", str(ser), "--duration", "0.05", "--out", str(out), *FAST],
            "cannot open the serial backend's devices: cannot open serial port", "ttyNONE",
            left=out)
    refused(capsys, ["home", "--config", str(ser)], "cannot open the serial backend's devices")


def test_a_log_that_cannot_be_written_mid_run_is_a_safe_stop(tmp_path: Path, capsys,  # noqa: ANN001
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    from hal.runlog import RunLog

    real = RunLog._emit
    calls = {"n": 0}

    def emit(self: RunLog, text: str, upto: int) -> None:
        calls["n"] += 1
        if calls["n"] > 2:  # the disk fills after two blocks of rows
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, text, upto)

    monkeypatch.setattr(RunLog, "_emit", emit)
    out = tmp_path / "o"
    got = main(["run", "--duration", "2", "--out", str(out), *FAST])
    stdout, err = capsys.readouterr()
    assert got == 3, err
    assert "log.csv: cannot write it (No space left on device)" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert any("No space left on device" in f for f in summary["faults"])
    assert summary["duration_s"] == 2.0 and "outputs in" in stdout


@pytest.mark.slow
def test_a_calibration_that_cannot_be_saved_is_kept(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """Minutes of calibration are not lost to a full disk: exit 3, the failed output named,
    the calibration and its report kept in a directory the message names."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full")
    import cv2

    from sim_backend.camera import SimStereoRig
    from vision.boards import BoardSpec
    from vision.calibration import load

    for i, (left, right) in enumerate(SimStereoRig().render_board_views(BoardSpec(), 8, seed=1)):
        cv2.imwrite(str(tmp_path / f"left_{i:02d}.png"), left)
        cv2.imwrite(str(tmp_path / f"right_{i:02d}.png"), right)
    got = main(["calibrate", "--left", str(tmp_path / "left_*.png"), "--right",
                str(tmp_path / "right_*.png"), "--out", "/dev/full", "--json",
                str(tmp_path / "report.json")])
    out, err = capsys.readouterr()
    assert got == 3, err
    assert "FAULT --out '/dev/full': cannot write it (No space left on device)" in err
    assert "Traceback" not in err and "stereo RMS" in out
    kept = Path(err.split("the calibration and its report are in ")[1].strip())
    assert load(kept / "stereo.yaml").rms_px > 0  # a whole, loadable calibration
    assert json.loads((tmp_path / "report.json").read_text()) == json.loads(
        (kept / "report.json").read_text())
    import shutil

    shutil.rmtree(kept)


def test_a_run_directory_that_cannot_be_written_at_the_start(tmp_path: Path, capsys,  # noqa: ANN001
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    real = Path.write_text

    def full(self: Path, text: str, *a: Any, **k: Any) -> int:
        if self.name == "scenario.yaml":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, text, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "o"
    refused(capsys, ["run", "--duration", "0.05", "--out", str(out), *FAST],
            f"{out}: cannot write the run's files (No space left on device); nothing was run",
            left=out)


@pytest.mark.parametrize(("item", "words"), [
    ("gain_presets=5", "gain_presets=5: must be a section"),
    ("gain_presets.default=[1]", "gain_presets.default=[1]: must be a mapping"),
    ("initial_error=null", "initial_error=None: must be a section"),
    ("gains=[1]", "gains=[1] must be a name"),
])
def test_scenario_sections_of_the_wrong_type(tmp_path: Path, capsys, item: str, words: str) -> None:  # noqa: ANN001
    out = tmp_path / "o"
    refused(capsys, ["run", "--set", item, "--out", str(out), *FAST], words, left=out)
