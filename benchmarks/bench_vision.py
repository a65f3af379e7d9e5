"""Cost of image measurement per frame: rendering the true camera's 640 × 480 view of the
`paper` board (with and without blur + intensity noise), extracting the marks (blobs and
centres of gravity), tracking, and one whole `paper` run with `measurement = image`.

    python benchmarks/bench_vision.py [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from timing import median_time

from vs25.marks import MarkTracker, detect_blobs
from vs25.presets import load_scenario
from vs25.render import BoardRenderer
from vs25.simulation import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    s = load_scenario("paper")
    renderer = BoardRenderer(s.target_points[:, :2], s.mark_radius)
    rng = np.random.default_rng(0)
    pose = s.initial_pose
    img = renderer.render(s.camera, pose)
    teach = MarkTracker(s.target_points[:, :2])
    desired = teach.update(renderer.render(s.camera, s.desired_pose)).points_px
    tracker = MarkTracker(desired)
    tracker.update(img)  # the first image's homography match, then tracking

    render_s = median_time(lambda: renderer.render(s.camera, pose), 15, 50)
    noisy_s = median_time(lambda: renderer.render(s.camera, pose, 1.0, 10.0, rng), 15, 50)
    detect_s = median_time(lambda: detect_blobs(img), 15, 50)
    track_s = median_time(lambda: tracker.update(img), 15, 50)
    first_s = median_time(lambda: MarkTracker(desired).update(img), 5, 5)
    image_run = load_scenario("paper", {"measurement": "image"})
    run_s = median_time(lambda: run(image_run), 3, 1)
    iterations = run(image_run).iterations
    numbers = {
        "render_ms": render_s * 1e3,
        "render_blur_noise_ms": noisy_s * 1e3,
        "detect_ms": detect_s * 1e3,
        "track_ms": track_s * 1e3,
        "frame_ms": (render_s + track_s) * 1e3,
        "frame_blur_noise_ms": (noisy_s + track_s) * 1e3,
        "first_match_ms": first_s * 1e3,
        "image_run_s": run_s,
        "image_run_iterations": iterations,
        "image_run_ms_per_image": run_s / iterations * 1e3,
    }
    if args.json:
        print(json.dumps(numbers))
    else:
        print(
            f"render 640×480: {numbers['render_ms']:.2f} ms (median), with blur 1 px and "
            f"noise 10: {numbers['render_blur_noise_ms']:.2f} ms"
        )
        print(
            f"extract (blobs + centroids): {numbers['detect_ms']:.2f} ms; with tracking "
            f"{numbers['track_ms']:.2f} ms; first image's homography match "
            f"{numbers['first_match_ms']:.1f} ms (once a run)"
        )
        print(
            f"render + extract per frame: {numbers['frame_ms']:.2f} ms "
            f"({numbers['frame_blur_noise_ms']:.2f} ms with blur and noise)"
        )
        print(
            f"whole paper run, image measurement: {run_s * 1e3:.0f} ms for {iterations} "
            f"images ({numbers['image_run_ms_per_image']:.2f} ms per image)"
        )


if __name__ == "__main__":
    main()
