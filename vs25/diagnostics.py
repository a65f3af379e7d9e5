"""The estimator's inside, as numbers for a live panel: H, its singular values, r = det H,
n*, θu, γ, the condition of M_v, and a local stability indicator under calibration errors.

Stability (§4, the argument after eq. 25): the task error e the controller regulates
obeys ė = L T with the twist T = −λ Ĉ e, so near the current state the loop contracts
when every eigenvalue of L Ĉ has a positive real part. L is the *true* interaction matrix
of the controller's own features (its miscalibrated x̂, ŷ, r̂, θ̂u, computed from the true
projection through its intrinsics), obtained here by central differences of the camera
pose; Ĉ is the controller's inverse model: for 2½-D (eq. 24)
Ĉ = [[d̂* M̂_v⁻¹, −d̂* M̂_v⁻¹ M̂_ω], [0, I]] from its estimated x̂, ŷ, γ̂, n̂; for IBVS
the matrix C of eq. (6) (then the 6 × 6 product Ĉ L, whose nonzero spectrum is L Ĉ's).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from vs25.camera import Intrinsics, project
from vs25.control import Controller, HalfwayController, ImageBasedController
from vs25.estimation import Estimate
from vs25.interaction import (
    m_omega,
    m_omega_log_depth,
    m_v,
    m_v_inverse,
    m_v_log_depth_inverse,
)
from vs25.lie import exp_se3
from vs25.scenario import Scenario
from vs25.simulation import Simulation, make_controller


class HomographyNumbers(NamedTuple):
    """One image's estimate, as the panel shows it.

    H (3, 3) scaled to σ2 = 1 with the sign giving r > 0; singular_values (3,) on that
    scale; r = d/d* (eq. 11) and det_H, equal on that scale (det(R + t n*ᵀ/d*) = 1 + nᵀt/d*);
    n_star (3,) the chosen normal in C*; thetau (3,) of c*Rc [rad]; gamma = nᵀp / r of the
    reference point (eq. 15); cond_Mv: 2-norm condition number of M_v (eq. 21);
    candidates: how many decompositions were valid; pure_rotation: H is a rotation to
    within rounding, n* is then a prior and not a measurement (warn the student).
    """

    H: np.ndarray
    singular_values: np.ndarray
    r: float
    det_H: float
    n_star: np.ndarray
    thetau: np.ndarray
    gamma: float
    cond_Mv: float
    candidates: int
    pure_rotation: bool


def homography_numbers(estimate: Estimate, reference_xy: np.ndarray) -> HomographyNumbers:
    """The panel's numbers from an Estimate and the reference point's normalised
    coordinates reference_xy (2,) in the controller's camera."""
    x, y = float(reference_xy[0]), float(reference_xy[1])
    n = estimate.n
    gamma = float(n[0] * x + n[1] * y + n[2]) / estimate.r
    return HomographyNumbers(
        H=estimate.H,
        singular_values=estimate.singular_values,
        r=estimate.r,
        det_H=float(np.linalg.det(estimate.H)),
        n_star=estimate.pose.n_star,
        thetau=estimate.thetau,
        gamma=gamma,
        cond_Mv=float(np.linalg.cond(m_v(x, y, gamma, n))),
        candidates=len(estimate.candidates),
        pure_rotation=bool(estimate.pose.pure_rotation),
    )


class Stability(NamedTuple):
    """eigenvalues (6,) complex of L Ĉ (sorted by real part); stable: all real parts > 0;
    L (m, 6) the true interaction matrix of the controller's features, C (6, m) its model."""

    eigenvalues: np.ndarray
    stable: bool
    L: np.ndarray
    C: np.ndarray


def true_interaction(
    probe: Controller,
    camera: Intrinsics,
    target_points: np.ndarray,
    oMc: np.ndarray,
    normal: np.ndarray | None = None,
    step: float = 1e-6,
) -> np.ndarray:
    """L (m, 6): d e / d T of the task error e (m,) (`ControlOutput.error`) of `probe`,
    computed from ideal projections by the true camera, w.r.t. the camera twist T (6,) in
    C, by central differences of oMc · exp(±step · T_i).

    `probe` is a controller built for this (`simulation.make_controller`), not the running
    one: compute() changes the normal its estimator keeps, reset here to `normal` before
    each evaluation. (A deep copy of the running controller does not do: the paper's
    linear system fills its matrix through strided views, which a copy detaches.)
    """
    estimator = getattr(probe, "estimator", None)

    def error(M: np.ndarray) -> np.ndarray:
        if estimator is not None:
            estimator.previous_normal = normal
        proj = project(camera, M, target_points)
        return probe.compute(proj.pixels_px, proj.depths).error

    columns = []
    for i in range(6):
        d = np.zeros(6)
        d[i] = step
        columns.append((error(oMc @ exp_se3(d)) - error(oMc @ exp_se3(-d))) / (2.0 * step))
    return np.column_stack(columns)


def inverse_model(controller: Controller, points_px: np.ndarray, estimate: Estimate | None):
    """Ĉ (6, m) with T = −λ Ĉ e, the controller's model at the image points_px (n, 2);
    None for a law without one here (PBVS)."""
    if isinstance(controller, HalfwayController):
        if estimate is None:
            return None
        xy = controller.camera.to_normalised(points_px)[controller.reference_point]
        x, y = float(xy[0]), float(xy[1])
        n = estimate.n
        gamma = float(n[0] * x + n[1] * y + n[2]) / estimate.r
        if controller.depth_feature == "r":
            Mv_inv, Mw = m_v_inverse(x, y, gamma, n), m_omega(x, y)
        else:
            Mv_inv, Mw = m_v_log_depth_inverse(x, y, gamma), m_omega_log_depth(x, y)
        C = np.zeros((6, 6))
        C[:3, :3] = controller.d_star * Mv_inv
        C[:3, 3:] = -controller.d_star * Mv_inv @ Mw
        C[3:, 3:] = np.eye(3)
        return C
    if isinstance(controller, ImageBasedController):
        if controller.matrix == "desired":
            return controller.C_desired
        return None  # 'current' and 'mean' use the true depths: no calibration model to test
    return None


def stability(
    scenario: Scenario,
    desired_px: np.ndarray,
    controller: Controller,
    oMc: np.ndarray,
    points_px: np.ndarray,
    estimate: Estimate | None,
) -> Stability | None:
    """The indicator at the camera pose oMc (4, 4), with the running controller's model
    at its measured points_px (n, 2) and estimate; desired_px (n, 2) the taught image.
    None where the law has no model here (PBVS, IBVS with true depths)."""
    C = inverse_model(controller, points_px, estimate)
    if C is None:
        return None
    probe = make_controller(scenario, desired_px)
    normal = None if estimate is None else estimate.pose.n_star
    L = true_interaction(probe, scenario.camera, scenario.target_points, oMc, normal)
    product = L @ C if L.shape[0] == 6 else C @ L
    ev = np.linalg.eigvals(product)
    ev = ev[np.argsort(ev.real)]
    return Stability(ev, bool((ev.real > 0.0).all()), L, C)


class Panel(NamedTuple):
    """What the live panel shows for the latest image (fields None when unavailable)."""

    numbers: HomographyNumbers | None
    stability: Stability | None


def panel(sim: Simulation) -> Panel:
    """The panel for a Simulation's latest step (about 2 ms: 13 controller evaluations)."""
    if not sim.steps:
        return Panel(None, None)
    st = sim.steps[-1]
    s = sim.scenario
    numbers = None
    if st.estimate is not None:
        ref = s.controller_camera.to_normalised(st.points_px)[s.reference_point]
        numbers = homography_numbers(st.estimate, ref)
    stab = None
    if np.isfinite(st.points_px).all() and st.visible.all():
        try:
            stab = stability(s, sim.desired_px, sim.controller, st.pose, st.points_px, st.estimate)
        except ValueError:  # the law's own errors (singular, degenerate) near a failure
            stab = None
    return Panel(numbers, stab)
