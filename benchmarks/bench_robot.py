"""Cost of one robot step per arm: camera Jacobian + damped mapping + integration, in µs.

`step_us` is one Jacobian step (FK, LOCAL camera Jacobian, damped pseudo-inverse, velocity
scaling, pin.integrate); `move_us` is a whole ArmCarrier.move (its sub-steps and corrections),
the cost the simulation pays per image. Run: python benchmarks/bench_robot.py [--json].
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_core import core_step_seconds
from timing import median_time

from robots import ARM_NAMES, build_arm_carrier
from robots.carrier import CORRECTIONS, SUBSTEPS
from robots.motion import damped_pinv, velocity_scale
from vs25.lie import exp_so3, inverse, make_pose

DESIRED = inverse(make_pose(np.eye(3), np.array([0.004, -0.003, 0.200])))
INITIAL = DESIRED @ make_pose(exp_so3(np.radians([5.0, -4.0, 20.0])), np.array([0.02, 0.03, -0.02]))
TWIST = np.array([0.002, -0.0015, 0.003, 0.01, -0.02, 0.015])  # small: stays in place


def _median_us(fn, repeats: int, batch: int) -> float:
    return 1e6 * median_time(fn, repeats, batch)


def bench_arm(name: str, repeats: int = 15, batch: int = 200) -> dict:
    carrier = build_arm_carrier(name, DESIRED, INITIAL)
    model = carrier.model
    data = model.createData()
    cid = carrier.controller_frame_id
    vmax = carrier.arm.velocity_limit
    q = carrier.q

    def step() -> None:
        pin.framesForwardKinematics(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, cid, pin.LOCAL)
        qdot = damped_pinv(J).J_pinv @ TWIST
        pin.integrate(model, q, qdot * (0.025 * velocity_scale(qdot, vmax)))

    def move() -> None:
        carrier.move(TWIST, 0.1)
        carrier.reset()

    return {
        "step_us": round(_median_us(step, repeats, batch), 2),
        "move_us": round(_median_us(move, repeats, batch // 10), 2),
        "nv": carrier.arm.nv,
    }


def main(argv: list[str] | None = None) -> None:
    """Print the median cost per arm (a table, or one JSON object with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--arms", nargs="*", default=list(ARM_NAMES), choices=ARM_NAMES)
    args = parser.parse_args(argv)
    results = {name: bench_arm(name) for name in args.arms}
    core_us = 1e6 * core_step_seconds()
    if args.json:
        print(
            json.dumps(
                {
                    "benchmark": "robot_step",
                    "unit": "us",
                    "substeps_per_move": SUBSTEPS,
                    "corrections_per_move": CORRECTIONS,
                    "arms": results,
                    "core_step_us": core_us,
                }
            )
        )
        return
    print(f"{'arm':8s} {'nv':>3s} {'step µs':>9s} {'move µs':>9s}")
    for name, r in results.items():
        print(f"{name:8s} {r['nv']:3d} {r['step_us']:9.1f} {r['move_us']:9.1f}")
    print(f"beside the core's 2½-D iteration (estimation + decomposition + law): {core_us:.1f} µs")


if __name__ == "__main__":
    main()
