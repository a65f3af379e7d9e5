"""Inverse kinematics of one frame: damped least squares on the SE(3) error, limits respected.

Used once per scenario (and per slider move in the app) to put the camera at its initial pose.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from robots.arms import JointLimits


class IKResult(NamedTuple):
    """Outcome of `solve_ik`: the best configuration found and how far its frame is."""

    q: np.ndarray  # (nq,) best configuration, inside the joint limits
    position_error: float  # metres, |translation of fMtarget|
    rotation_error: float  # radians, angle of the rotation of fMtarget
    iterations: int
    converged: bool


def clamp_to_limits(q: np.ndarray, limits: JointLimits) -> np.ndarray:
    """q (nq,) with each bounded joint clipped into [lower, upper] (in place, returned)."""
    q[limits.idx_q] = np.clip(q[limits.idx_q], limits.lower, limits.upper)
    return q


def solve_ik(
    model: pin.Model,
    frame_id: int,
    wMf_target: np.ndarray,
    q_seed: np.ndarray,
    limits: JointLimits,
    *,
    tol_position: float = 1e-8,
    tol_rotation: float = 1e-8,
    max_iterations: int = 200,
    damping: float = 1e-6,
    max_step: float = 0.3,
) -> IKResult:
    """Bring frame `frame_id` to wMf_target (4, 4) from q_seed (nq,) by damped Gauss–Newton.

    Each step solves J dq = log6(wMf⁻¹ wMf_target) (J the LOCAL frame Jacobian) in the
    damped least-squares sense, caps |dq| at `max_step` rad, and clips joints into limits.
    """
    data = model.createData()
    target = pin.SE3(np.asarray(wMf_target, dtype=float))
    q = clamp_to_limits(np.array(q_seed, dtype=float), limits)
    best = (math.inf, q.copy(), math.inf, math.inf)
    eye6 = np.eye(6)
    for it in range(max_iterations + 1):
        pin.framesForwardKinematics(model, data, q)
        err = pin.log6(data.oMf[frame_id].actInv(target)).vector
        pos_err = float(np.linalg.norm(err[:3]))
        rot_err = float(np.linalg.norm(err[3:]))
        score = pos_err + 0.1 * rot_err  # 0.1 m per radian
        if score < best[0]:
            best = (score, q.copy(), pos_err, rot_err)
        if pos_err < tol_position and rot_err < tol_rotation:
            return IKResult(q, pos_err, rot_err, it, True)
        if it == max_iterations:
            break
        J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
        lam = damping + 1e-3 * min(score, 1.0)  # more damping far from the goal
        dq = J.T @ np.linalg.solve(J @ J.T + lam * eye6, err)
        n = float(np.linalg.norm(dq))
        if n > max_step:
            dq *= max_step / n
        q = clamp_to_limits(pin.integrate(model, q, dq), limits)
    _, q_best, pos_err, rot_err = best
    return IKResult(q_best, pos_err, rot_err, max_iterations, False)


def solve_ik_from_seeds(
    model: pin.Model,
    frame_id: int,
    wMf_target: np.ndarray,
    seeds: list[np.ndarray],
    limits: JointLimits,
    *,
    random_seeds: int = 8,
    rng_seed: int = 0,
) -> IKResult:
    """`solve_ik` from each seed in turn, then from random configurations; first success wins.

    Returns the closest attempt when none converges (its errors say how far IK got).
    """
    rng = np.random.default_rng(rng_seed)
    attempts = [np.asarray(s, dtype=float) for s in seeds]
    best: IKResult | None = None
    k = 0
    while True:
        if k < len(attempts):
            seed = attempts[k]
        elif k < len(attempts) + random_seeds:
            seed = _random_configuration(model, limits, rng)
        else:
            break
        k += 1
        result = solve_ik(model, frame_id, wMf_target, seed, limits)
        if result.converged:
            return result
        if best is None or (
            result.position_error + 0.1 * result.rotation_error
            < best.position_error + 0.1 * best.rotation_error
        ):
            best = result
    assert best is not None
    return best


def _random_configuration(
    model: pin.Model, limits: JointLimits, rng: np.random.Generator
) -> np.ndarray:
    angles = rng.uniform(-math.pi, math.pi, model.nv)
    q = np.empty(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        a = angles[jm.idx_v]
        if jm.nq == 2:
            q[jm.idx_q : jm.idx_q + 2] = (math.cos(a), math.sin(a))
        else:
            q[jm.idx_q] = a
    lo, hi = limits.lower, limits.upper
    q[limits.idx_q] = lo + (hi - lo) * rng.uniform(0.15, 0.85, len(lo))
    return q
