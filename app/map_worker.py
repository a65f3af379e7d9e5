"""The convergence map's computation, in a child process: `python -m app.map_worker`.

The batch loop holds the GIL for tens of milliseconds per image at N = 10 000: in the lab's
own process it would stall every tab's live loop. The child is a plain subprocess (not
multiprocessing: that would re-import the parent's main script), it imports only numpy,
OpenCV, vs25 and app.sweep, and talks through its pipes:

    stdin   one pickled job dict (the scenario's to_dict(), the plan's options, the laws);
            then any byte, or end of file (the parent went away), cancels the batch
    stdout  frames (8-byte big-endian length, pickled tuple):
            ("progress", law, iteration, runs finished, runs in all)   ≤ 10 a second
            ("done", payload)   initial_poses, params, axes, results, image (BGR), cell_px
            ("error", message)  a bad option or anything unforeseen (one line)

A cancelled batch still sends "done" with what it has (the runs still going "cancelled").
"""

from __future__ import annotations

import os
import pickle
import struct
import sys
import threading
import time
from typing import Any, BinaryIO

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
    from app.sweep import cell_centres_px, render_map, start_visible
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
        "start_visible": start_visible(plan.batch).tolist(),
    }


def write_frame(stream: BinaryIO, message: tuple) -> None:
    """One message on stream: its pickle's length (8 bytes, big-endian), then the pickle."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack(">Q", len(data)) + data)
    stream.flush()


def read_frame(stream: BinaryIO) -> tuple | None:
    """The next message of stream, None at its end."""
    head = stream.read(8)
    if len(head) < 8:
        return None
    (size,) = struct.unpack(">Q", head)
    data = stream.read(size)
    return None if len(data) < size else pickle.loads(data)


def main() -> int:
    """The child: read the job, compute it, write the outcome; stdin's next byte stops it."""
    out = sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but frames on the real stdout
    stdin = sys.stdin.buffer
    stop = threading.Event()
    try:
        job = pickle.load(stdin)
    except Exception as exc:
        write_frame(out, ("error", f"could not read the job: {type(exc).__name__}: {exc}"))
        return 2

    def watch() -> None:
        stdin.read(1)  # a byte: cancel; end of file: the parent is gone, stop too
        stop.set()

    threading.Thread(target=watch, daemon=True).start()
    try:
        try:
            payload = compute(job, lambda m: write_frame(out, m), stop.is_set)
        except (BrokenPipeError, OSError) as exc:
            if isinstance(exc, BrokenPipeError) or stop.is_set():
                return 1  # the parent is gone: nobody to tell
            write_frame(out, ("error", f"{type(exc).__name__}: {exc}"))
        except ValueError as exc:  # InputError: a bad option, said in one line
            write_frame(out, ("error", str(exc)))
        except Exception as exc:  # anything unforeseen: the parent shows it as the status
            write_frame(out, ("error", f"{type(exc).__name__}: {exc}"))
        else:
            write_frame(out, ("done", payload))
    except BrokenPipeError:
        return 1
    return 0


def _exit(code: int) -> None:
    """End the child at once: its stdin watcher may still be blocked in a read, which a
    normal interpreter shutdown would trip over."""
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    _exit(main())
