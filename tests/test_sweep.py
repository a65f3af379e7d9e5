"""`vs25 sweep` writes its CSV and PNG map; `vs25 run --figures` the paper's figures."""

from __future__ import annotations

import csv

import cv2
import numpy as np

from app.cli import main
from app.sweep import STATUS_COLOURS


def test_grid_sweep_writes_csv_and_map(tmp_path, capsys) -> None:
    out = tmp_path / "map"
    code = main(
        ["sweep", "--grid", "rotation_deg=0:90:2", "--grid", "distance_m=0.2:0.3:3",
         "--laws", "2.5d,ibvs", "--out", str(out)]
    )  # fmt: skip
    stdout, stderr = capsys.readouterr()
    assert code == 0
    assert "2.5d: 100.0 % converged" in stdout and "ibvs:" in stdout
    assert "runs done" in stderr  # the progress bar
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 2 * 6
    assert {r["law"] for r in rows} == {"2.5d", "ibvs"}
    assert rows[0]["rotation_deg"] == "0" and rows[0]["status"] == "converged"
    img = cv2.imread(str(out / "sweep.png"))
    # the first panel's first cell (rotation 0, distance 0.2: the goal itself) is converged
    assert tuple(int(c) for c in img[30 + 10, 10]) == STATUS_COLOURS["converged"]


def test_random_sweep_with_calibration_errors(tmp_path, capsys) -> None:
    out = tmp_path / "rand"
    code = main(
        ["sweep", "--random", "40", "--focal-error", "20", "--principal-error", "20",
         "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 3 * 40
    pct = np.array([float(r["focal_percent"]) for r in rows])
    assert np.abs(pct).max() <= 20 and np.abs(pct).max() > 0
    assert (out / "sweep.png").stat().st_size > 0


def test_bad_sweep_options(tmp_path, capsys) -> None:
    for args in (
        ["--grid", "nope=0:1:2"],
        ["--grid", "distance_m=0:1"],
        ["--grid", "distance_m=-1:1:3"],
        ["--laws", "2d"],
        ["--random", "0"],
        ["--random", "5", "--focal-error", "150"],
        ["--random", "5", "--dstar-range", "x"],
        ["--scenario", "nope"],
    ):
        code = main(["sweep", *args, "--quiet", "--out", str(tmp_path)])
        err = capsys.readouterr().err
        assert code == 2, args
        assert err.startswith("vs25: error:") and err.count("\n") == 1, (args, err)


def test_run_figures(tmp_path, capsys) -> None:
    out = tmp_path / "fig"
    code = main(["run", "--scenario", "near-goal", "--figures", str(out)])
    assert code == 0
    names = sorted(p.name for p in out.iterdir())
    assert "run.json" in names and "run.csv" in names
    pngs = [n for n in names if n.endswith(".png")]
    assert len(pngs) == 6
    for name in pngs:
        img = cv2.imread(str(out / name))
        assert img is not None and (img < 250).any()  # something is drawn
    lines = (out / "run.csv").read_text().splitlines()
    assert lines[0].startswith("k,t_s,x_m")
    assert len(lines) > 10
