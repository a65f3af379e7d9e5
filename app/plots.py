"""The live plots (uPlot in the GUI): the paper's Figs. 12–16 against the iteration.

`PlotHistory` accumulates the curves from the simulation's steps (pure numpy, tested);
`LabPlots` owns the uPlot handles and pushes a history into them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import viser
import viser.uplot as uplot

from app.image_pane import point_color
from vs25.simulation import Step

XYZ_COLORS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z curves


@dataclass
class PlotHistory:
    """One row per processed image: k, θu (deg, 3), r, the reference point's pixel error
    (u, v), every point's pixel error norm (n), V (cm/s, 3) and Ω (deg/s, 3).

    An image whose estimate could not be computed repeats the previous θu and r (uPlot
    draws no NaN), 0 before any estimate.
    """

    n_points: int
    reference_point: int
    k: list[float] = field(default_factory=list)
    thetau_deg: list[np.ndarray] = field(default_factory=list)
    r: list[float] = field(default_factory=list)
    ref_error_px: list[np.ndarray] = field(default_factory=list)
    point_error_px: list[np.ndarray] = field(default_factory=list)
    v_cm_s: list[np.ndarray] = field(default_factory=list)
    omega_deg_s: list[np.ndarray] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.k)

    def append(self, step: Step) -> None:
        """Add the curves' values of one processed image."""
        if step.estimate is not None:
            thetau = np.degrees(step.estimate.thetau)
            r = float(step.estimate.r)
        else:
            thetau = self.thetau_deg[-1] if self.thetau_deg else np.zeros(3)
            r = self.r[-1] if self.r else 0.0
        self.k.append(float(step.k))
        self.thetau_deg.append(np.asarray(thetau, dtype=float))
        self.r.append(r)
        self.ref_error_px.append(np.asarray(step.errors_px[self.reference_point], dtype=float))
        self.point_error_px.append(np.sqrt((np.asarray(step.errors_px) ** 2).sum(axis=1)))
        self.v_cm_s.append(np.asarray(step.twist[:3], dtype=float) * 100.0)
        self.omega_deg_s.append(np.degrees(np.asarray(step.twist[3:], dtype=float)))

    def widths(self) -> dict[str, int]:
        """Number of curves of each plot."""
        n = self.n_points
        return {"thetau": 3, "r": 1, "ref_error": 2, "point_error": n, "v": 3, "omega": 3}

    def arrays(self) -> dict[str, tuple[np.ndarray, ...]]:
        """Each plot's uPlot data: (x, y1, y2, ...), 1-D float arrays of equal length.

        An empty history gives x = (0, 1) and NaN curves: viser's uPlot chart stays blank
        for good when it is created or updated with zero-length arrays.
        """
        if not self.k:
            x = np.array([0.0, 1.0])
            return {
                name: (x, *(np.full(2, np.nan) for _ in range(width)))
                for name, width in self.widths().items()
            }
        x = np.asarray(self.k, dtype=float)

        def cols(rows: list[np.ndarray], width: int) -> tuple[np.ndarray, ...]:
            a = np.asarray(rows, dtype=float).reshape(len(rows), width)
            a = np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)
            return tuple(a[:, i].copy() for i in range(width))

        return {
            "thetau": (x, *cols(self.thetau_deg, 3)),
            "r": (x, *cols([np.array([v]) for v in self.r], 1)),
            "ref_error": (x, *cols(self.ref_error_px, 2)),
            "point_error": (x, *cols(self.point_error_px, self.n_points)),
            "v": (x, *cols(self.v_cm_s, 3)),
            "omega": (x, *cols(self.omega_deg_s, 3)),
        }


def _series(labels: tuple[str, ...], colors: tuple[str, ...]) -> tuple[uplot.Series, ...]:
    out: list[uplot.Series] = [uplot.Series(label="image k")]
    for label, color in zip(labels, colors, strict=True):
        out.append(uplot.Series(label=label, stroke=color, width=2))
    return tuple(out)


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def plot_specs(n_points: int) -> dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """name → (title, series labels, colours) of each plot."""
    return {
        "thetau": ("θu (deg) — Fig. 12", ("θux", "θuy", "θuz"), XYZ_COLORS),
        "r": ("r = d/d* — Fig. 13", ("r",), ("#9467bd",)),
        "ref_error": ("reference point error (px) — Fig. 14", ("u − u*", "v − v*"), XYZ_COLORS[:2]),
        "point_error": (
            "every point's error |p − p*| (px) — Fig. 16",
            tuple(f"point {j}" for j in range(n_points)),
            tuple(_hex(point_color(j)) for j in range(n_points)),
        ),
        "v": ("V (cm/s) — Fig. 15", ("Vx", "Vy", "Vz"), XYZ_COLORS),
        "omega": ("Ω (deg/s) — Fig. 15", ("Ωx", "Ωy", "Ωz"), XYZ_COLORS),
    }


class LabPlots:
    """The six uPlot charts of one lab, in the GUI container that is current when built."""

    def __init__(self, gui: viser.GuiApi, n_points: int) -> None:
        self.n_points = n_points
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        self.shown = 0  # rows of the history currently in the charts
        self._history: PlotHistory | None = None  # the history they show
        empty = PlotHistory(n_points, 0).arrays()
        for name, (title, labels, colors) in plot_specs(n_points).items():
            self.handles[name] = gui.add_uplot(
                data=empty[name],
                series=_series(labels, colors),
                title=title,
                scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                legend=uplot.Legend(show=True),
                aspect=1.6,
            )

    def update(self, history: PlotHistory) -> bool:
        """Push history into the charts if it changed; True when something was sent."""
        if history is self._history and len(history) == self.shown:
            return False
        data = history.arrays()
        for name, handle in self.handles.items():
            handle.data = data[name]
        self.shown = len(history)
        self._history = history
        return True
