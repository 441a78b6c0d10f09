"""The run log names every column by its unit: a described robot's orientation axes are
``*_rad``, and an older log whose orientation columns were ``*_m`` still plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hal.logcolumns import current_name
from hal.runlog import read_log
from paradapt.cli import main

PLANAR = str(Path(__file__).resolve().parents[2] / "paradapt" / "robots" / "planar4.yaml")


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("units") / "run"
    assert main(["run", "--robot", PLANAR, "--duration", "0.3", "--out", str(out), "--quiet",
                 "--no-plots", "--no-mcap"]) == 0
    return out


def test_orientation_columns_are_named_rad(planar_run: Path) -> None:
    header = (planar_run / "log.csv").read_text().splitlines()[0].split(",")
    for name in ("th_rad", "th_d_rad", "e_th_rad", "nu_th_rad_per_s", "th_true_rad"):
        assert name in header
    assert not [c for c in header if c.startswith(("th_", "e_th_", "nu_th_")) and "_m" in c]
    # the position axes keep metres
    assert {"x_m", "y_d_m", "e_x_m", "nu_y_m_per_s", "x_true_m"} <= set(header)


def test_old_names_map_to_the_unit_named_ones() -> None:
    assert current_name("rx_m") == "rx_rad"
    assert current_name("e_th_m") == "e_th_rad"
    assert current_name("nu_rz_m_per_s") == "nu_rz_rad_per_s"
    assert current_name("ry_true_m") == "ry_true_rad"
    assert current_name("th_d_m") == "th_d_rad"
    for kept in ("x_m", "q1_m", "l1_m", "u1_n", "phi_rad", "est_a1x", "t_s"):
        assert current_name(kept) == kept


def test_an_old_style_log_still_plots(planar_run: Path, tmp_path: Path) -> None:
    """A run directory whose log.csv has the older ``th_m`` names: read_log returns the
    ``_rad`` names with the same values, and ``paradapt plot`` draws its figures."""
    old = tmp_path / "old"
    old.mkdir()
    for f in planar_run.iterdir():
        if f.is_file() and f.name != ".paradapt.lock":
            (old / f.name).write_bytes(f.read_bytes())
    text = (old / "log.csv").read_text()
    header, _, body = text.partition("\n")
    legacy = [c.replace("_rad", "_m") if c.startswith(("th", "e_th", "nu_th")) else c
              for c in header.split(",")]
    assert "th_m" in legacy and "nu_th_m_per_s" in legacy
    (old / "log.csv").write_text(",".join(legacy) + "\n" + body)

    new, back = read_log(planar_run / "log.csv"), read_log(old / "log.csv")
    assert list(back) == list(new)
    np.testing.assert_array_equal(back["e_th_rad"], new["e_th_rad"])

    figs = tmp_path / "figs"
    assert main(["plot", str(old), "--out", str(figs)]) == 0
    assert sorted(p.name for p in figs.iterdir()) == [
        "efforts.png", "error.png", "estimates.png", "path.png"]
