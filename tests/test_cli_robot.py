"""`vs25 run --robot`: the arm's run under the run contract, and its one-line errors."""

from __future__ import annotations

import json

import numpy as np

from app.cli import main


def test_run_with_the_panda_logs_joints_and_setup(tmp_path, capsys) -> None:
    out = tmp_path / "arm.json"
    code = main(["run", "--scenario", "paper", "--robot", "panda", "--out", str(out)])
    assert code == 0
    assert "converged after 66 images" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["scenario"]["robot"] == "panda"
    setup = data["scenario"]["robot_setup"]
    assert setup["arm"] == "panda" and len(setup["joint_names"]) == 7
    assert np.asarray(setup["eMc"]).shape == (4, 4)
    q = np.asarray(data["log"]["q"])
    assert q.shape == (data["result"]["iterations"], 7)
    assert np.abs(np.diff(q, axis=0)).max() > 1e-3  # the arm really moved


def test_hand_eye_error_is_in_the_resolved_scenario(tmp_path, capsys) -> None:
    out = tmp_path / "he.json"
    code = main(
        [
            "run",
            "--scenario",
            "paper",
            "--robot",
            "ur5",
            "--set",
            "hand_eye_rotation_error_deg=[2, 0, 0]",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert data["scenario"]["hand_eye_rotation_error_deg"] == [2.0, 0.0, 0.0]
    assert data["result"]["status"] == "converged"


def test_unknown_arm_lists_the_available_ones(capsys) -> None:
    assert main(["run", "--scenario", "paper", "--robot", "r2d2"]) == 2
    err = capsys.readouterr().err
    assert "panda" in err and "ur5" in err and err.count("\n") == 1


def test_unreachable_initial_pose_is_one_line_and_a_status(tmp_path, capsys) -> None:
    out = tmp_path / "u.json"
    far = 'initial_pose_in_desired={"translation": [0, 0, -1.2]}'
    assert (
        main(["run", "--scenario", "paper", "--robot", "panda", "--set", far, "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err
    assert err.startswith("vs25: error: unreachable:") and err.count("\n") == 1
    assert json.loads(out.read_text())["result"]["status"] == "unreachable"
