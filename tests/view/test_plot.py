"""``paradapt plot``: the four figures rebuilt from a run directory, in three formats."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hal.runlog import read_log
from paradapt.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plot") / "run"
    assert main(["run", "--duration", "0.6", "--out", str(out), "--quiet", "--no-plots"]) == 0
    return out


MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-"}


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_plot_writes_the_four_figures_in_each_format(run_dir: Path, tmp_path: Path,
                                                     fmt: str, capsys) -> None:  # noqa: ANN001
    out = tmp_path / fmt
    assert main(["plot", str(run_dir), "--format", fmt, "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"{n}.{fmt}" for n in ("error", "path", "efforts", "estimates"))
    for p in out.iterdir():
        head = p.read_bytes()[:200]
        if fmt == "svg":
            assert b"<svg" in p.read_bytes()[:2000]
        else:
            assert head.startswith(MAGIC[fmt]), p
    assert str(out / f"error.{fmt}") in capsys.readouterr().out


def test_figures_hold_the_logged_data(run_dir: Path) -> None:
    from paradapt.plots import load_run, run_figures

    robot, logs, truth, limits = load_run(run_dir)
    log = read_log(run_dir / "log.csv")
    figs = run_figures(robot, logs, truth, limits)
    err_line = figs["error"].axes[0].lines[0]
    np.testing.assert_array_equal(err_line.get_xdata(), log["t_s"])
    np.testing.assert_allclose(err_line.get_ydata(), 1e3 * (log["x_true_m"] - log["x_d_m"]))
    u_line = figs["efforts"].axes[2].lines[0]
    np.testing.assert_array_equal(u_line.get_ydata(), log["u3_n"])
    # the limits of the scenario (2 N within the data's range is drawn, 80 N is named)
    assert limits == (2.0, 80.0)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert truth == summary["true_parameters"]
    est_ax = figs["estimates"].axes[0]
    assert est_ax.lines[-1].get_ydata()[0] == pytest.approx(truth["c"])


def test_a_killed_run_without_summary_plots(run_dir: Path, tmp_path: Path) -> None:
    killed = tmp_path / "killed"
    killed.mkdir()
    # a killed run: no summary.json, run.json, and a log cut mid-line
    (killed / "scenario.yaml").write_text((run_dir / "scenario.yaml").read_text())
    text = (run_dir / "log.csv").read_text()
    (killed / "log.csv").write_text(text[: len(text) * 2 // 3])
    assert main(["plot", str(killed), "--format", "svg"]) == 0
    assert (killed / "estimates.svg").stat().st_size > 1000
    from paradapt.plots import load_run

    robot, logs, truth, _ = load_run(killed)
    assert truth == robot.true_parameters().as_dict(robot)
    assert 0 < len(next(iter(logs.values()))["t_s"]) < len(read_log(run_dir / "log.csv")["t_s"])


def test_a_compare_directory_overlays_its_runs(tmp_path: Path) -> None:
    base = tmp_path / "cmp"
    assert main(["compare", "--duration", "0.3", "--controllers", "theorem1,nominal",
                 "--out", str(base), "--quiet", "--no-plots"]) == 0
    from paradapt.plots import load_run, run_figures

    robot, logs, truth, limits = load_run(base)
    assert list(logs) == ["nominal", "theorem1"]
    fig = run_figures(robot, logs, truth, limits)["error"]
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["nominal", "theorem1"]


def test_not_a_run_directory_is_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert main(["plot", str(tmp_path)]) == 2
    assert "no log.csv" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "absent")]) == 2


def test_importing_the_plots_switches_no_backend() -> None:
    code = ("import matplotlib, sys; before = matplotlib.rcParams._get_backend_or_none(); "
            "import paradapt.plots; "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'; "
            "assert matplotlib.rcParams._get_backend_or_none() == before, 'backend switched'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_format_choices_agree() -> None:
    from paradapt.commands.plot import FORMATS as CLI
    from paradapt.plots import FORMATS

    assert CLI == FORMATS
