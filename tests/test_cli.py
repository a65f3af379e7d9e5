"""The `vs25` command: the run contract's JSON, and one-line errors (exit 2, no traceback)
for every bad input the core issue lists."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from app.cli import main
from vs25.presets import PRESETS


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenarios_lists_every_preset(capsys) -> None:
    code, out, _ = run_cli(capsys, "scenarios")
    assert code == 0
    assert out.split() == list(PRESETS)


def test_run_writes_the_contract(tmp_path, capsys) -> None:
    out_file = tmp_path / "run.json"
    code, out, _ = run_cli(
        capsys, "run", "--scenario", "paper", "--law", "2.5d", "--out", str(out_file)
    )
    assert code == 0
    assert out.startswith("paper [2.5d]: converged after")
    data = json.loads(out_file.read_text())
    sc = data["scenario"]
    for key in (
        "name",
        "law",
        "dt",
        "gain",
        "max_iterations",
        "stop_px",
        "d_star_guess",
        "reference_point",
        "camera",
        "controller_camera",
        "target_points",
        "desired_pose",
        "initial_pose",
        "noise_px",
        "seed",
    ):
        assert key in sc
    assert sc["reference_point"] == 0
    res = data["result"]
    assert res["status"] == "converged" and res["final_max_error_px"] < 0.5
    n = res["iterations"]
    log = data["log"]
    for key in (
        "pose",
        "v",
        "omega",
        "thetau_deg",
        "r",
        "ref_error_px",
        "max_error_px",
        "points_px",
    ):
        assert len(log[key]) == n
    assert np.allclose(log["pose"][0], sc["initial_pose"])
    assert log["max_error_px"][-1] == res["final_max_error_px"]
    first = data["first_estimate"]
    assert np.allclose(first["true_rotation_thetau_deg"], [28.1, -34.0, 96.1])


def test_a_run_json_replays_to_the_same_result(tmp_path, capsys) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    run_cli(
        capsys,
        "run",
        "--scenario",
        "paper-coarse-calibration",
        "--set",
        "noise_px=0.2",
        "--out",
        str(a),
    )
    code, _, _ = run_cli(capsys, "run", "--scenario", str(a), "--out", str(b))
    assert code == 0
    la, lb = json.loads(a.read_text())["log"], json.loads(b.read_text())["log"]
    assert la["points_px"] == lb["points_px"]


def test_ibvs_ends_features_left_image(capsys) -> None:
    code, out, _ = run_cli(capsys, "run", "--scenario", "paper", "--law", "ibvs")
    assert code == 0 and "features_left_image" in out


def test_toml_scenario_file(tmp_path, capsys) -> None:
    f = tmp_path / "task.toml"
    f.write_text(
        'law = "pbvs"\ngain = 0.5\n[initial_pose_in_desired]\n'
        "translation = [0.01, 0.01, -0.05]\nthetau_deg = [3.0, 3.0, 10.0]\n"
    )
    code, out, _ = run_cli(capsys, "run", "--scenario", str(f))
    assert code == 0 and out.startswith("task [pbvs]: converged")


def _file(tmp_path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


BAD = [
    (["--scenario", "nope"], "unknown scenario 'nope'"),
    (["--scenario", "paper", "--set", "law=magic"], "law must be one of 2.5d, ibvs, pbvs"),
    (["--scenario", "missing.json"], "scenario file not found"),
    (["--scenario", "paper", "--set", "gain=NaN"], "gain must be a finite number"),
    (["--scenario", "paper", "--set", "dt=0"], "dt must be > 0"),
    (["--scenario", "paper", "--set", "gain=-1"], "gain must be > 0"),
    (["--scenario", "paper", "--set", "d_star_guess=0"], "d_star_guess must be > 0"),
    (["--scenario", "paper", "--set", "stop_px=0"], "stop_px must be > 0"),
    (["--scenario", "paper", "--set", "camera.fx=0"], "camera.fx must be > 0"),
    (["--scenario", "paper", "--set", "controller_camera.fy=-5"], "controller_camera"),
    (
        ["--scenario", "paper", "--set", "target_points=[[0,0,0],[0.1,0,0],[0,0.1,0]]"],
        "at least 4 points",
    ),
    (
        [
            "--scenario",
            "paper",
            "--set",
            "target_points=[[0,0,0],[0.01,0,0],[0.02,0,0],[0.03,0,0]]",
        ],
        "general position",
    ),
    (
        [
            "--scenario",
            "paper",
            "--set",
            "initial_pose=[[1.1,0,0,0],[0,1,0,0],[0,0,1,-0.2],[0,0,0,1]]",
        ],
        "not orthonormal",
    ),
    (
        [
            "--scenario",
            "paper",
            "--set",
            "initial_pose=[[1,0,0,0],[0,-1,0,0],[0,0,-1,0.2],[0,0,0,1]]",
        ],
        "behind the target plane",
    ),
    (
        ["--scenario", "paper", "--set", 'initial_pose_in_desired={"translation": [0.2, 0, 0]}'],
        "outside the image",
    ),
    (["--scenario", "paper", "--set", "gian=1"], "unknown scenario key 'gian'"),
    (["--scenario", "paper", "--set", "reference_point=9"], "reference_point must be in [0, 6]"),
]


@pytest.mark.parametrize(("args", "message"), BAD)
def test_bad_input_is_one_line_exit_2(capsys, args, message) -> None:
    code, _out, err = run_cli(capsys, "run", *args)
    assert code == 2
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_malformed_files(tmp_path, capsys) -> None:
    bad_json = _file(tmp_path, "bad.json", "{gain: 1")
    code, _, err = run_cli(capsys, "run", "--scenario", bad_json)
    assert code == 2 and "bad.json is not valid JSON" in err
    bad_toml = _file(tmp_path, "bad.toml", "gain = = 1")
    code, _, err = run_cli(capsys, "run", "--scenario", bad_toml)
    assert code == 2 and "bad.toml is not valid TOML" in err
    nan = _file(tmp_path, "nan.json", '{"d_star_guess": NaN}')
    code, _, err = run_cli(capsys, "run", "--scenario", nan)
    assert code == 2 and "d_star_guess must be a finite number" in err


def test_console_script_exit_status() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "run", "--scenario", "paper", "--law", "nope"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
