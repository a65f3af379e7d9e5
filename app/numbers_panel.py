"""The live numbers: the estimator's inside for the latest image, as one markdown block.

`numbers_markdown` turns a `vs25.diagnostics.Panel` into text (pure, tested); `NumbersPanel`
owns the markdown handle and sends the text only when it changed. The session computes the
panel at most `RATE_HZ` times a second (about 2 ms each), never every frame.
"""

from __future__ import annotations

import numpy as np
import viser

from app.decomposition_view import rotation_warning
from vs25.diagnostics import Panel
from vs25.estimation import Estimate

RATE_HZ = 5.0  # panel updates per second at most
DIGITS = 4  # decimals of H, σ, r and det H


def _vec(v: np.ndarray, digits: int = 3) -> str:
    return "(" + ", ".join(f"{float(x):+.{digits}f}" for x in v) + ")"


def _eigenvalue(z: complex) -> str:
    if abs(z.imag) < 1e-9:
        return f"{z.real:.3g}"
    return f"{z.real:.3g} {'+' if z.imag > 0 else '−'} {abs(z.imag):.3g}i"


def numbers_markdown(panel: Panel, estimate: Estimate | None, k: int | None) -> str:
    """The panel's text for image k (None: none processed yet); estimate: that image's,
    for the pure-rotation warning."""
    if k is None:
        return "*No image processed yet: Step or Run.*"
    lines = [f"**Image {k}**"]
    nb = panel.numbers
    if nb is None:
        lines.append("H could not be estimated from this image.")
    else:
        warning = rotation_warning(estimate)
        if warning:
            lines.append(warning)
        rows = "\n".join(
            "  ".join(f"{float(x):+.{DIGITS}f}" for x in row) for row in np.asarray(nb.H)
        )
        lines.append(f"H (scaled to σ₂ = 1):\n\n```\n{rows}\n```\n")
        lines.append(
            "singular values σ = ("
            + ", ".join(f"{float(x):.{DIGITS}f}" for x in nb.singular_values)
            + ")"
        )
        lines.append(
            f"r = d/d* = **{nb.r:.{DIGITS}f}** · det H = **{nb.det_H:.{DIGITS}f}** (equal: σ₂ = 1)"
        )
        lines.append(
            f"n* = {_vec(nb.n_star)} ({nb.candidates} valid solution"
            f"{'s' if nb.candidates != 1 else ''})"
        )
        theta = np.degrees(np.asarray(nb.thetau, dtype=float))
        lines.append(f"θu = {_vec(theta, 2)}° (|θu| = {float(np.linalg.norm(theta)):.2f}°)")
        lines.append(f"γ = {nb.gamma:.4f} · cond(M_v) = {nb.cond_Mv:.3g}")
    st = panel.stability
    if st is None:
        lines.append(
            "stability: *no calibration model to test for this law* (PBVS, or IBVS "
            "with the true depths)"
        )
    else:
        word = (
            "<span style='color:green'>**stable**</span>: all real parts > 0"
            if st.stable
            else "<span style='color:red'>**not stable**</span>: some real part ≤ 0"
        )
        ev = ", ".join(_eigenvalue(complex(z)) for z in st.eigenvalues)
        lines.append(f"{word}  \neigenvalues of L·Ĉ: {ev}")
    return "  \n".join(lines)


class NumbersPanel:
    """The live numbers' markdown, in the GUI container current when built."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.text = numbers_markdown(Panel(None, None), None, None)
        self.markdown = gui.add_markdown(self.text)

    def show(self, text: str) -> bool:
        """Send text if it differs from what is shown; True when sent."""
        if text == self.text:
            return False
        self.text = text
        self.markdown.content = text
        return True
