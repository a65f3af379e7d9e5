"""Interaction matrices: how features move with the camera twist (V, Ω) expressed in C.

Signs are derived for this project's conventions (CONVENTIONS.md) and checked against
finite differences of the simulated projection in tests/test_interaction.py; where the
paper's transcription differs, the docstring says so.
"""

from __future__ import annotations

import numpy as np

from vs25.errors import SingularLaw


def point_interaction(xy: np.ndarray, Z: np.ndarray | float) -> np.ndarray:
    """L(s, Z) (2n, 6) of normalised points xy (n, 2) at depths Z (n,) (eqs. 2–4).

    Rows (ẋ_j, ẏ_j). Eq. (4)'s row for ẏ reads (1 + y², −xy, −x), as here.
    """
    x = xy[:, 0]
    y = xy[:, 1]
    inv_z = 1.0 / np.broadcast_to(np.asarray(Z, dtype=float), x.shape)
    L = np.empty((2 * len(x), 6))
    L[0::2, 0] = -inv_z
    L[0::2, 1] = 0.0
    L[0::2, 2] = x * inv_z
    L[0::2, 3] = x * y
    L[0::2, 4] = -(1.0 + x * x)
    L[0::2, 5] = y
    L[1::2, 0] = 0.0
    L[1::2, 1] = -inv_z
    L[1::2, 2] = y * inv_z
    L[1::2, 3] = 1.0 + y * y
    L[1::2, 4] = -x * y
    L[1::2, 5] = -x
    return L


def m_v(x: float, y: float, gamma: float, n: np.ndarray) -> np.ndarray:
    """M_v (3, 3) of eq. (21): d*·(ṡ, ṙ) = M_v V for the point s = (x, y) and r = d/d*."""
    return np.array(
        [
            [-gamma, 0.0, gamma * x],
            [0.0, -gamma, gamma * y],
            [-n[0], -n[1], -n[2]],
        ]
    )


def m_v_inverse(x: float, y: float, gamma: float, n: np.ndarray) -> np.ndarray:
    """M_v⁻¹ in closed form (eq. 25), det M_v = −γ² nᵀp.

    The transcription of eq. (25) puts 1/γ on the third column; solving M_v V = b by hand
    (and tests against numpy's inverse) puts it on the first two columns instead.
    """
    nx, ny, nz = n.tolist() if isinstance(n, np.ndarray) else (float(c) for c in n)
    ntp = nx * x + ny * y + nz
    if abs(ntp) < 1e-9 or abs(gamma) < 1e-9:
        raise SingularLaw(
            "M_v is singular: the optical axis lies in the target plane (nᵀp = 0) "
            "or the reference point is at infinity (γ = 0)."
        )
    g = 1.0 / gamma
    k = -1.0 / ntp
    # Each entry times k in plain floats, then one array (cheaper than k * array).
    return np.array(
        [
            [k * ((nz + ny * y) * g), k * (-ny * x * g), k * x],
            [k * (-nx * y * g), k * ((nz + nx * x) * g), k * y],
            [k * (-nx * g), k * (-ny * g), k * 1.0],
        ]
    )


def m_omega(x: float, y: float) -> np.ndarray:
    """M_ω (3, 3) of eq. (22): the point's rotational rows, and 0 for r (d does not change
    when the camera turns). The transcription's (2, 2) entry "uv" is −xy here."""
    return np.array(
        [
            [x * y, -(1.0 + x * x), y],
            [1.0 + y * y, -x * y, -x],
            [0.0, 0.0, 0.0],
        ]
    )


def m_v_log_depth(x: float, y: float, gamma: float) -> np.ndarray:
    """M_v (3, 3) with log(Z/Z*) of the reference point as third feature (T-RA 1999):
    d log Z / dt = −V_z / Z − y ω_x + x ω_y, and 1/Z = γ/d*."""
    return gamma * np.array([[-1.0, 0.0, x], [0.0, -1.0, y], [0.0, 0.0, -1.0]])


def m_v_log_depth_inverse(x: float, y: float, gamma: float) -> np.ndarray:
    """Inverse of m_v_log_depth in closed form (upper triangular)."""
    if abs(gamma) < 1e-9:
        raise SingularLaw("M_v is singular: the reference point is at infinity (γ = 0).")
    return np.array([[-1.0, 0.0, -x], [0.0, -1.0, -y], [0.0, 0.0, -1.0]]) / gamma


def m_omega_log_depth(x: float, y: float) -> np.ndarray:
    """M_ω (3, 3) with log(Z/Z*) as third feature."""
    return np.array(
        [
            [x * y, -(1.0 + x * x), y],
            [1.0 + y * y, -x * y, -x],
            [-y, x, 0.0],
        ]
    )
