"""The batched runs reproduce the single runs: same statuses, same number of images, and
the same twists to 1e-9 (noise-free), per law, from random starts and calibration errors."""

from __future__ import annotations

import numpy as np
import pytest

from vs25.analytic_decomposition import decompose_inria
from vs25.batch import STATUSES, make_batch, run_batch, run_laws
from vs25.errors import InputError
from vs25.presets import load_scenario
from vs25.sampling import optical_axis_poses, random_visible_poses
from vs25.simulation import Simulation, run

N_RUNS = 6


@pytest.fixture(scope="module")
def base():
    return load_scenario("paper", {"max_iterations": 300})


@pytest.fixture(scope="module")
def batches(base):
    rng = np.random.default_rng(11)
    poses = random_visible_poses(rng, base, 2 * N_RUNS)
    exact = make_batch(base, poses[:N_RUNS])
    calibrated = make_batch(
        base,
        poses[N_RUNS:],
        focal_scale=1.0 + rng.uniform(-0.2, 0.2, N_RUNS),
        principal_offset_px=rng.uniform(-20.0, 20.0, (N_RUNS, 2)),
        d_star_guess=0.2 * np.exp(rng.uniform(np.log(0.5), np.log(2.0), N_RUNS)),
    )
    return {"exact": exact, "calibration errors": calibrated}


@pytest.mark.parametrize("law", ["2.5d", "ibvs", "pbvs"])
@pytest.mark.parametrize("kind", ["exact", "calibration errors"])
def test_batch_agrees_with_single_runs(batches, law: str, kind: str) -> None:
    batch = batches[kind]
    result = run_batch(batch, law, log=True)
    for i in range(batch.size):
        single = run(batch.scenario_at(i, law))
        assert result.status[i] == single.status
        assert result.iterations[i] == single.iterations
        twists = np.array([st.twist for st in single.steps])
        assert np.abs(result.twists[: single.iterations, i] - twists).max() < 1e-9
        assert result.final_max_error_px[i] == pytest.approx(single.final_max_error_px, abs=1e-6)
        poses = np.array([st.pose for st in single.steps])
        assert np.abs(result.poses[: single.iterations, i] - poses).max() < 1e-9


def test_unbounded_image_matches_simulation_without_field_of_view(base, batches) -> None:
    batch = batches["exact"]
    result = run_batch(batch, "ibvs", field_of_view=False)
    for i in range(batch.size):
        single = Simulation(batch.scenario_at(i, "ibvs"), field_of_view=False).run()
        assert (result.status[i], result.iterations[i]) == (single.status, single.iterations)


def test_decomposition_gives_opencvs_candidates() -> None:
    import cv2

    rng = np.random.default_rng(5)
    for _ in range(20):
        n = rng.normal(size=3)
        n[2] = abs(n[2]) + 1.0
        n /= np.linalg.norm(n)
        R = cv2.Rodrigues(rng.normal(scale=0.7, size=3))[0]
        H = R + np.outer(rng.normal(scale=0.3, size=3), n)
        H /= np.linalg.svd(H, compute_uv=False)[1]
        Rs, ts, ns, rotation = decompose_inria(H[None])
        _, Rcv, tcv, ncv = cv2.decomposeHomographyMat(H, np.eye(3))
        assert not rotation[0]
        assert np.allclose(Rs[0], np.array(Rcv), atol=1e-12)
        assert np.allclose(ts[0], np.array(tcv)[:, :, 0], atol=1e-12)
        assert np.allclose(ns[0], np.array(ncv)[:, :, 0], atol=1e-12)


def test_finished_runs_are_frozen_and_statuses_are_words(batches) -> None:
    result = run_batch(batches["exact"], "ibvs", log=True)
    assert set(result.status) <= set(STATUSES)
    for i, k in enumerate(result.iterations):
        assert np.isnan(result.twists[k:, i]).all()
        assert np.allclose(result.twists[k - 1, i], 0.0) or result.status[i] == "max_iterations"
    assert (result.min_margin_px[result.status == "converged"] > 0).all()


def test_progress_and_cancellation(batches) -> None:
    seen = []
    results = run_laws(batches["exact"], ("2.5d", "ibvs"), progress=seen.append)
    assert next(p.law for p in seen) == "2.5d" and seen[-1].law == "ibvs"
    assert seen[-1].finished == seen[-1].total
    assert set(results) == {"2.5d", "ibvs"}
    calls = []
    stopped = run_laws(batches["exact"], should_stop=lambda: calls.append(1) or len(calls) > 3)
    assert list(stopped) == ["2.5d"] and stopped["2.5d"].cancelled
    assert (stopped["2.5d"].status == "cancelled").all()
    assert (stopped["2.5d"].iterations == 3).all()


def test_noise_is_seeded(base) -> None:
    noisy = base.with_changes(noise_px=0.5, seed=3)
    batch = make_batch(noisy, random_visible_poses(np.random.default_rng(0), noisy, 4))
    a, b = run_batch(batch, "2.5d"), run_batch(batch, "2.5d")
    assert (a.status == b.status).all() and np.array_equal(a.final_pose, b.final_pose)


def test_optical_axis_grid(base) -> None:
    poses = optical_axis_poses(base, [0.0, 90.0], [0.2, 0.4])
    assert poses.shape == (2, 2, 4, 4)
    assert np.allclose(poses[0, 0], base.desired_pose)
    assert np.isclose(poses[1, 1][2, 3], -0.4, atol=1e-9)


def test_bad_batch_input(base) -> None:
    with pytest.raises(InputError, match="disagree"):
        make_batch(base, np.tile(base.initial_pose, (3, 1, 1)), d_star_guess=[0.1, 0.2])
    with pytest.raises(InputError, match="rigid"):
        make_batch(base, np.ones((2, 4, 4)))
    with pytest.raises(InputError, match="d_star_guess"):
        make_batch(base, d_star_guess=-1.0)
    with pytest.raises(InputError, match="focal_scale"):
        make_batch(base, focal_scale=0.0)
    with pytest.raises(InputError, match="estimator"):
        run_batch(make_batch(base.with_changes(estimator="dlt")), "2.5d")
    with pytest.raises(InputError, match="measurement"):
        run_batch(make_batch(base.with_changes(measurement="image")), "ibvs")
    with pytest.raises(InputError, match="law"):
        run_laws(make_batch(base), ("2d",))
    with pytest.raises(InputError, match="run index"):
        make_batch(base).scenario_at(5)
