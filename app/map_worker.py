"""The convergence map's computation, run in a child process (multiprocessing 'spawn').

The batch loop holds the GIL for tens of milliseconds per image at N = 10 000: in the lab's
own process it would stall every tab's live loop. The child gets plain values (a job dict:
the scenario's `to_dict()`, the plan's options, the laws), builds the plan, runs every law
batched, draws the map, and sends back through a queue:

    ("progress", law, iteration, runs finished, runs in all)   at most 10 times a second
    ("done", payload)        payload: initial_poses, params, axes, results, image (BGR)
    ("error", message)       a bad option or anything unforeseen (one line)

A stop event set by the parent cancels the batch (the runs still going become "cancelled")
and the child still sends "done" with what it has. This module imports only vs25 and
app.sweep, so the child starts in well under a second.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

PROGRESS_PERIOD_S = 0.1  # the child reports progress at most this often


def plan_from_job(job: dict[str, Any]):
    """The SweepPlan a job dict describes (random starts or a rotation × distance grid)."""
    from app.sweep import parse_axis, plan_grid, plan_random
    from vs25.scenario import from_dict

    scenario = from_dict(job["scenario"])
    if job["mode"] == "grid":
        axes = [parse_axis(f"rotation_deg={job['rotation']}")]
        axes.append(parse_axis(f"distance_m={job['distance']}"))
        return plan_grid(scenario, axes)
    return plan_random(scenario, int(job["count"]), int(job["seed"]))


def compute(job: dict[str, Any], send, should_stop) -> dict[str, Any]:
    """Run the job: plan, every law batched, the map image; send(("progress", ...)) on
    the way. Returns the "done" payload (plain arrays and dicts)."""
    from app.sweep import cell_centres_px, render_map
    from vs25.batch import run_laws

    plan = plan_from_job(job)
    last = [0.0]

    def progress(p) -> None:
        now = time.monotonic()
        if now - last[0] >= PROGRESS_PERIOD_S or p.finished == p.total:
            last[0] = now
            send(("progress", p.law, p.iteration, p.finished, p.total))

    results = run_laws(plan.batch, job["laws"], progress=progress, should_stop=should_stop)
    return {
        "initial_poses": plan.batch.initial_poses,
        "params": dict(plan.params),
        "axes": [(a.name, np.asarray(a.values)) for a in plan.axes],
        "results": {
            law: {
                "status": r.status,
                "iterations": r.iterations,
                "final_max_error_px": r.final_max_error_px,
                "min_margin_px": r.min_margin_px,
                "path_length_m": r.path_length_m,
                "cancelled": r.cancelled,
            }
            for law, r in results.items()
        },
        "image": render_map(plan, results) if results else None,
        "cell_px": cell_centres_px(plan) if results else None,
    }


def child_main(job: dict[str, Any], out_queue, stop_event) -> None:
    """The child process's entry point: compute the job and put the outcome on out_queue."""
    try:
        payload = compute(job, out_queue.put, stop_event.is_set)
    except ValueError as exc:  # InputError: a bad option, said in one line
        out_queue.put(("error", str(exc)))
    except Exception as exc:  # anything unforeseen: the parent shows it as the status
        out_queue.put(("error", f"{type(exc).__name__}: {exc}"))
    else:
        out_queue.put(("done", payload))
