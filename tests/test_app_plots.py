"""The plots' data: one row per image, in the GUI's units, never empty arrays."""

from __future__ import annotations

import numpy as np

from app.plots import PlotHistory, plot_specs
from vs25.simulation import Simulation


def test_history_of_the_paper_run(paper):
    sim = Simulation(paper)
    history = PlotHistory(len(paper.target_points), paper.reference_point)
    while (step := sim.step()) is not None:
        history.append(step)
    assert len(history) == 66 and sim.status == "converged"
    data = history.arrays()
    specs = plot_specs(len(paper.target_points))
    assert set(data) == set(specs)
    for name, arrays in data.items():
        assert len(arrays) == 1 + len(specs[name][1])
        assert all(a.shape == (66,) and np.isfinite(a).all() for a in arrays)
    first = sim.steps[0]
    assert np.allclose([a[0] for a in data["thetau"][1:]], np.degrees(first.estimate.thetau))
    assert np.allclose([a[0] for a in data["v"][1:]], first.twist[:3] * 100.0)
    assert np.allclose([a[0] for a in data["omega"][1:]], np.degrees(first.twist[3:]))
    assert data["point_error"][1 + paper.reference_point][-1] < 0.5


def test_an_empty_history_gives_a_blank_two_point_chart(paper):
    data = PlotHistory(7, 0).arrays()
    for arrays in data.values():
        assert np.array_equal(arrays[0], [0.0, 1.0])
        assert all(np.isnan(a).all() for a in arrays[1:])


def test_a_lost_estimate_repeats_the_last_value(paper):
    sim = Simulation(paper.with_changes(law="ibvs"))
    history = PlotHistory(7, 0)
    while (step := sim.step()) is not None:
        history.append(step)
    assert sim.status == "features_left_image"
    thetau = history.arrays()["thetau"]
    assert all(np.isfinite(a).all() for a in thetau)
