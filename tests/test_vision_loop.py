"""The servo loop on rendered images: convergence on extracted centroids, which
estimators survive noise and outliers, r = det H, the stability indicator, new keys."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.diagnostics import panel
from vs25.errors import InputError
from vs25.presets import load_scenario
from vs25.simulation import STATUS_WORDS, Simulation, run


@pytest.mark.parametrize("name", ["paper", "paper-coarse-calibration"])
def test_image_measurement_converges_on_extracted_centroids(name: str) -> None:
    sim = Simulation(load_scenario(name, {"measurement": "image"}))
    result = sim.run()
    assert result.status == "converged", result.message
    assert result.final_max_error_px < 0.5
    assert sim.last_image is not None and sim.last_image.shape == (480, 640)
    assert sim.last_marks is not None and sim.last_marks.ok.all()
    # Measured on extracted centroids: not the ideal projections of the mark centres.
    s = sim.scenario
    last = result.steps[-1]
    from vs25.camera import project

    ideal = project(s.camera, last.pose, s.target_points).pixels_px
    assert not np.allclose(last.points_px, ideal, atol=1e-6)
    assert np.allclose(last.pose, s.desired_pose, atol=3e-3)


def test_image_run_with_blur_and_intensity_noise_converges() -> None:
    over = {"measurement": "image", "blur_px": 1.0, "intensity_noise": 10.0, "seed": 2}
    result = run(load_scenario("paper", over))
    assert result.status == "converged", result.message


SURVIVAL = {
    "1 of 7 outliers": {"outlier_fraction": 1 / 7},
    "2 of 7 outliers": {"outlier_fraction": 2 / 7},
    "image, noise 10 + 1 of 7 outliers": {
        "measurement": "image",
        "intensity_noise": 10.0,
        "blur_px": 1.0,
        "outlier_fraction": 1 / 7,
    },
}


@pytest.mark.parametrize("label", list(SURVIVAL))
def test_which_estimators_survive_outliers(label: str) -> None:
    rows = {}
    for estimator in ("linear", "dlt", "ransac"):
        over = dict(SURVIVAL[label], estimator=estimator, seed=3, max_iterations=300)
        r = run(load_scenario("paper", over))
        rows[estimator] = r
        assert r.status in STATUS_WORDS
    print(
        f"\n[{label}] "
        + "; ".join(
            f"{e}: {r.status} after {r.iterations} images ({r.final_max_error_px:.2f} px)"
            for e, r in rows.items()
        )
    )
    assert rows["ransac"].status == "converged"
    assert rows["linear"].status != "converged"  # one wrong mark spoils the least squares


def test_outliers_are_recorded_and_spare_the_reference_point() -> None:
    s = load_scenario("paper", {"outlier_fraction": 2 / 7, "estimator": "ransac"})
    result = run(s)
    masks = np.array([st.outliers for st in result.steps])
    assert (masks.sum(axis=1) == 2).all() and not masks[:, s.reference_point].any()
    assert "outliers" in result.to_json_dict()["log"]


def test_r_equals_det_H_once_scaled_to_unit_middle_singular_value() -> None:
    sim = Simulation(load_scenario("paper-coarse-calibration", {"measurement": "image"}))
    checked = 0
    while (st := sim.step()) is not None:
        numbers = panel(sim).numbers if st.k % 5 == 0 else None
        if numbers is not None:
            assert numbers.singular_values[1] == pytest.approx(1.0)
            # Exact in exact arithmetic; OpenCV's decomposition of a measured H to ~1e-6.
            assert numbers.det_H == pytest.approx(numbers.r, rel=1e-5)
            checked += 1
    assert checked > 5


def test_stability_indicator_is_positive_for_the_coarse_calibration() -> None:
    sim = Simulation(load_scenario("paper-coarse-calibration"))
    while (st := sim.step()) is not None:
        if st.k % 10 == 0 and not sim.finished:
            p = panel(sim)
            assert p.stability is not None and p.stability.stable
            assert p.numbers.cond_Mv >= 1.0 and p.numbers.gamma > 0.0
    first = Simulation(load_scenario("paper", {"law": "ibvs"}))
    first.step()
    assert not panel(first).stability.stable  # IBVS from the paper's start: it is lost


def test_stability_indicator_sees_the_rotation_coupling_with_exact_calibration() -> None:
    """With exact calibration L Ĉ = [[I, *], [0, L_ω]]: eigenvalues 1 and those of the θu
    Jacobian, 1 and sinc θ / sinc²(θ/2) ± iθ/2."""
    sim = Simulation(load_scenario("paper"))
    sim.step()
    ev = panel(sim).stability.eigenvalues
    theta = np.linalg.norm(sim.steps[0].estimate.thetau)
    a = np.sinc(theta / np.pi) / np.sinc(theta / 2 / np.pi) ** 2
    expected = np.sort_complex(np.array([1, 1, 1, 1, a + 0.5j * theta, a - 0.5j * theta]))
    assert np.allclose(np.sort_complex(ev), expected, atol=1e-5)


def test_default_measurement_is_ideal_and_unchanged() -> None:
    s = load_scenario("paper")
    assert s.measurement == "ideal" and s.outlier_fraction == 0.0
    sim = Simulation(s)
    sim.step()
    assert sim.last_image is None and sim.steps[0].outliers is None
    d = s.to_dict()
    for key in ("measurement", "mark_radius", "blur_px", "intensity_noise", "outlier_fraction"):
        assert key in d


def test_an_image_scenario_replays_from_its_dict() -> None:
    s = load_scenario("paper", {"measurement": "image", "mark_radius": 0.004, "blur_px": 0.5})
    from vs25.scenario import from_dict

    again = from_dict(dict(s.to_dict(), reference_point=s.reference_point))
    assert again.to_dict() == s.to_dict()


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("measurement", "camera", "measurement must be one of ideal, image"),
        ("mark_radius", -0.001, "mark_radius must be > 0"),
        ("mark_radius", 0.02, "mark_radius 0.02 m: marks"),
        ("blur_px", -1.0, "blur_px must be ≥ 0"),
        ("intensity_noise", "loud", "intensity_noise must be a number"),
        ("outlier_fraction", 1.0, "outlier_fraction must be in [0, 1)"),
    ],
)
def test_bad_values_of_the_new_keys_give_one_line_errors(key, value, message) -> None:
    over = {key: value}
    if key == "mark_radius":
        over["measurement"] = "image"
    with pytest.raises(InputError) as exc:
        load_scenario("paper", over)
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)
