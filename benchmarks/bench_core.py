"""Cost of the 2½-D core: one iteration (estimation + decomposition + law, the `paper`
board's 7 points) and the whole `paper` run.

    python benchmarks/bench_core.py [--json]
"""

from __future__ import annotations

import argparse
import json

from timing import median_time

from vs25.presets import load_scenario
from vs25.simulation import Simulation, run


def core_step_seconds() -> float:
    """Median time of one 2½-D iteration on a mid-run image of the `paper` run."""
    sim = Simulation(load_scenario("paper"))
    for _ in range(10):  # a mid-run image: two valid decompositions, no special case
        sim.step()
    points_px = sim.steps[-1].points_px
    controller = sim.controller
    return median_time(lambda: controller.compute(points_px), repeat=15, number=2000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    scenario = load_scenario("paper")
    step_s = core_step_seconds()
    run_s = median_time(lambda: run(scenario), repeat=7, number=3)
    iterations = run(scenario).iterations
    numbers = {
        "step_us": step_s * 1e6,
        "run_s": run_s,
        "run_iterations": iterations,
        "loop_us_per_image": run_s / iterations * 1e6,
    }
    if args.json:
        print(json.dumps(numbers))
    else:
        print(f"one 2½-D iteration (7 points): {numbers['step_us']:.1f} µs (median)")
        print(
            f"whole paper run: {run_s * 1e3:.1f} ms for {iterations} images "
            f"({numbers['loop_us_per_image']:.0f} µs per image with projection and logging)"
        )


if __name__ == "__main__":
    main()
