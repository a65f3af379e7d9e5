"""Every interaction matrix against finite differences of the simulated projection: the
camera is moved by oMc · exp(ε e_i) and the features are recomputed from the true geometry."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.interaction import (
    m_omega,
    m_omega_log_depth,
    m_v,
    m_v_inverse,
    m_v_log_depth,
    m_v_log_depth_inverse,
    point_interaction,
)
from vs25.lie import exp_se3, inverse, log_so3, thetau_jacobian

from .conftest import random_visible_pose

EPS = 1e-6


def geometry(scenario, oMc):
    """True normalised points (n, 2), depths (n,), plane normal n and distance d in C."""
    cMo = inverse(oMc)
    X = scenario.target_points @ cMo[:3, :3].T + cMo[:3, 3]
    n = cMo[:3, 2]
    return X[:, :2] / X[:, 2:], X[:, 2], n, float(n @ cMo[:3, 3])


def features_25d(scenario, oMc, ref: int, log_depth: bool = False) -> np.ndarray:
    """(x, y, r or log Z/Z*, θu of c*Rc) of the reference point, from the true poses."""
    xy, Z, _, d = geometry(scenario, oMc)
    _, Zd, _, dd = geometry(scenario, scenario.desired_pose)
    third = np.log(Z[ref] / Zd[ref]) if log_depth else d / dd
    cdMc = inverse(scenario.desired_pose) @ oMc
    return np.concatenate([xy[ref], [third], log_so3(cdMc[:3, :3])])


def finite_difference(f, oMc) -> np.ndarray:
    cols = []
    for i in range(6):
        e = np.zeros(6)
        e[i] = EPS
        cols.append((f(oMc @ exp_se3(e)) - f(oMc @ exp_se3(-e))) / (2 * EPS))
    return np.column_stack(cols)


def poses(scenario, count=8):
    rng = np.random.default_rng(11)
    return [random_visible_pose(rng, scenario) for _ in range(count)]


def test_point_interaction_matrix(paper) -> None:
    for oMc in poses(paper):
        xy, Z, _, _ = geometry(paper, oMc)
        fd = finite_difference(lambda M: geometry(paper, M)[0].ravel(), oMc)
        assert np.allclose(point_interaction(xy, Z), fd, atol=1e-6)


@pytest.mark.parametrize("log_depth", [False, True])
def test_25d_interaction_matrix(paper, log_depth: bool) -> None:
    """(ṡ, ṙ, d(θu)/dt) = [[M_v/d*, M_ω], [0, L_ω]] (V, Ω), eq. (20) with L_ω for θu."""
    ref = paper.reference_point
    for oMc in poses(paper):
        xy, Z, n, d = geometry(paper, oMc)
        _, _, _, d_star = geometry(paper, paper.desired_pose)
        x, y = xy[ref]
        r = d / d_star
        gamma = (n @ [x, y, 1.0]) / r
        assert 1.0 / Z[ref] == pytest.approx(gamma / d_star)  # eq. (15)
        if log_depth:
            Mv, Mw = m_v_log_depth(x, y, gamma), m_omega_log_depth(x, y)
        else:
            Mv, Mw = m_v(x, y, gamma, n), m_omega(x, y)
        thetau = log_so3((inverse(paper.desired_pose) @ oMc)[:3, :3])
        L = np.block([[Mv / d_star, Mw], [np.zeros((3, 3)), thetau_jacobian(thetau)]])
        fd = finite_difference(lambda M: features_25d(paper, M, ref, log_depth), oMc)
        assert np.allclose(L, fd, atol=1e-6)


def test_mv_inverse_closed_form(paper) -> None:
    for oMc in poses(paper):
        xy, _, n, _d = geometry(paper, oMc)
        x, y = xy[0]
        gamma = (n @ [x, y, 1.0]) / 1.3
        assert np.allclose(m_v_inverse(x, y, gamma, n), np.linalg.inv(m_v(x, y, gamma, n)))
        assert np.linalg.det(m_v(x, y, gamma, n)) == pytest.approx(-(gamma**2) * (n @ [x, y, 1]))
        assert np.allclose(
            m_v_log_depth_inverse(x, y, gamma), np.linalg.inv(m_v_log_depth(x, y, gamma))
        )


def test_pbvs_features(paper) -> None:
    """s = (c*t_c, θu): d(c*t_c)/dt = c*Rc V, which the PBVS law inverts."""
    for oMc in poses(paper, 4):

        def f(M):
            cdMc = inverse(paper.desired_pose) @ M
            return np.concatenate([cdMc[:3, 3], log_so3(cdMc[:3, :3])])

        cdMc = inverse(paper.desired_pose) @ oMc
        L = np.zeros((6, 6))
        L[:3, :3] = cdMc[:3, :3]
        L[3:, 3:] = thetau_jacobian(log_so3(cdMc[:3, :3]))
        assert np.allclose(L, finite_difference(f, oMc), atol=1e-6)
