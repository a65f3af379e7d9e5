"""Batched servoing (vs25/batch.py): servo steps per second, single and batched (N = 1,
100, 10 000), the whole sweep of 10 000 random starts in the half space (every mark seen
at the start) for the three laws, exact and with ±20 % focal / ±20 px principal-point
errors, and why the 2½-D failures fail.

    python benchmarks/bench_batch.py [--json] [--samples 10000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from vs25.batch import make_batch, run_batch
from vs25.control import LAWS
from vs25.presets import load_scenario
from vs25.sampling import random_visible_poses
from vs25.simulation import run


def single_steps_per_s(scenario, poses: np.ndarray, law: str) -> float:
    """Images per second of single runs (vs25.simulation.run) from poses (M, 4, 4)."""
    steps = 0
    t0 = time.perf_counter()
    for oMc in poses:
        steps += run(scenario.with_changes(initial_pose=oMc, law=law)).iterations
    return steps / (time.perf_counter() - t0)


def batched_steps_per_s(scenario, poses: np.ndarray, law: str) -> float:
    """Images per second (summed over the runs) of one batch of the poses (N, 4, 4)."""
    batch = make_batch(scenario, poses)
    t0 = time.perf_counter()
    result = run_batch(batch, law)
    return float(result.iterations.sum()) / (time.perf_counter() - t0)


def sweep(scenario, poses: np.ndarray, rng: np.random.Generator, calibration: bool) -> dict:
    """The three laws over poses; with calibration, per-run errors U(±20 %), U(±20 px)."""
    n = len(poses)
    kwargs = {}
    if calibration:
        kwargs = {
            "focal_scale": 1.0 + rng.uniform(-0.2, 0.2, n),
            "principal_offset_px": rng.uniform(-20.0, 20.0, (n, 2)),
        }
    batch = make_batch(scenario, poses, **kwargs)
    out: dict = {"seconds": 0.0, "laws": {}}
    results = {}
    for law in LAWS:
        t0 = time.perf_counter()
        res = results[law] = run_batch(batch, law)
        seconds = time.perf_counter() - t0
        out["seconds"] += seconds
        out["laws"][law] = {
            "convergence_rate": res.convergence_rate,
            "counts": res.counts(),
            "seconds": seconds,
            "steps_per_s": float(res.iterations.sum()) / seconds,
        }
    out["halfway_failures"] = explain_failures(batch, results["2.5d"])
    return out


def explain_failures(batch, result) -> dict:
    """The 2½-D runs that failed: which marks were outside the image when they stopped
    (the reference point or others), and what they do in an unbounded image."""
    failed = np.flatnonzero(result.status != "converged")
    if len(failed) == 0:
        return {"count": 0}
    sub = make_batch(
        batch.scenario,
        batch.initial_poses[failed],
        focal_scale=batch.controller[failed, 0] / batch.scenario.camera.fx,
        principal_offset_px=batch.controller[failed, 2:] - [batch.scenario.camera.cx,
                                                           batch.scenario.camera.cy],
    )  # fmt: skip
    logged = run_batch(sub, "2.5d", log=True)
    cam = batch.scenario.camera
    ref = batch.scenario.reference_point
    ref_lost = 0
    for i, k in enumerate(logged.iterations):
        px = logged.points_px[k - 1, i]
        out = (px[:, 0] < 0) | (px[:, 0] >= cam.width) | (px[:, 1] < 0) | (px[:, 1] >= cam.height)
        ref_lost += bool(out[ref])
    unbounded = run_batch(sub, "2.5d", field_of_view=False)
    return {
        "count": len(failed),
        "statuses": logged.counts(),
        "reference_point_left_image": int(ref_lost),
        "unbounded_image": unbounded.counts(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--samples", type=int, default=10_000, help="sweep size")
    args = parser.parse_args()

    scenario = load_scenario("paper")
    rng = np.random.default_rng(2026)
    t0 = time.perf_counter()
    poses = random_visible_poses(rng, scenario, args.samples)
    sampling_s = time.perf_counter() - t0
    numbers: dict = {"samples": args.samples, "sampling_s": sampling_s, "steps_per_s": {}}
    for law in LAWS:
        rates = {"single": single_steps_per_s(scenario, poses[:20], law)}
        for n in (1, 100):
            rates[f"batch_{n}"] = batched_steps_per_s(scenario, poses[:n], law)
        numbers["steps_per_s"][law] = rates
    numbers["exact"] = sweep(scenario, poses, rng, calibration=False)
    numbers["calibration_20"] = sweep(scenario, poses, rng, calibration=True)
    for law in LAWS:
        numbers["steps_per_s"][law][f"batch_{args.samples}"] = numbers["exact"]["laws"][law][
            "steps_per_s"
        ]
    if args.json:
        print(json.dumps(numbers))
        return
    print(f"{args.samples} random visible starts drawn in {sampling_s:.2f} s")
    print("servo steps per second (images, summed over runs):")
    for law, rates in numbers["steps_per_s"].items():
        print(f"  {law:>5}: " + ", ".join(f"{k} {v:,.0f}" for k, v in rates.items()))
    for key, title in (("exact", "exact calibration"), ("calibration_20", "±20 % f, ±20 px c")):
        info = numbers[key]
        print(f"sweep, {title}: {info['seconds']:.1f} s for {args.samples} starts × 3 laws")
        for law, li in info["laws"].items():
            print(f"  {law:>5}: {100 * li['convergence_rate']:5.1f} % converged  {li['counts']}")
        f = info["halfway_failures"]
        if f["count"]:
            print(
                f"  2.5d failures: {f['count']} {f['statuses']}; the reference point left the "
                f"image in {f['reference_point_left_image']}; unbounded image: "
                f"{f['unbounded_image']}"
            )


if __name__ == "__main__":
    main()
