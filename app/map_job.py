"""One convergence-map computation in the background, and what it found.

`MapJob` starts a child process (`python -m app.map_worker`) from its own thread, follows
its progress through the child's pipes and cancels it on request; the lab's live loop only
reads `MapJob.state()`, so it never waits for the batch and never competes with it for the
GIL. At most `MAX_WORKERS` maps compute at once in the whole server (the others wait for a
free worker). `MapResult` holds the outcome: the starts, every law's statuses, the map
image, where each start sits on it.
"""

from __future__ import annotations

import logging
import os
import pickle
import queue
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from app.map_worker import read_frame
from app.sweep import STATUS_COLOURS
from vs25.batch import BatchResult
from vs25.control import LAWS
from vs25.scenario import Scenario

log = logging.getLogger(__name__)

MAX_WORKERS = 2  # maps computed at once in the whole server (this machine has 2 cores)
MAX_RANDOM_STARTS = 10_000
CANCEL_GRACE_S = 3.0  # a cancelled child that has not answered by then is terminated
_WORKERS = threading.BoundedSemaphore(MAX_WORKERS)
# What the batch cannot simulate, and the value the map uses instead.
_BATCH_DEFAULTS = {
    "robot": (None, "the free-flying camera (the batch has no arm)"),
    "measurement": ("ideal", "ideal points (the batch renders no image)"),
    "outlier_fraction": (0.0, "no outliers"),
    "estimator": ("linear", "the paper's linear estimator"),
}


@dataclass(frozen=True)
class MapOptions:
    """What the map tab asks for: random starts (count, seed) or a rotation × distance grid
    (each axis START:STOP:COUNT, degrees and metres), and the laws."""

    mode: str = "random"  # "random" or "grid"
    count: int = 500
    seed: int = 0
    rotation: str = "-180:180:19"  # turn about the desired optical axis [deg]
    distance: str = "0.1:0.6:11"  # distance along it to the board [m]
    laws: tuple[str, ...] = LAWS


def batch_scenario(scenario: Scenario) -> tuple[Scenario, list[str]]:
    """scenario as the batch can run it, and a note for every setting it had to replace."""
    changes, notes = {}, []
    for key, (value, what) in _BATCH_DEFAULTS.items():
        if getattr(scenario, key) != value:
            changes[key] = value
            notes.append(what)
    return (scenario.with_changes(**changes) if changes else scenario), notes


def make_job(scenario: Scenario, options: MapOptions) -> dict[str, Any]:
    """The child's job: plain values only (the scenario as its to_dict())."""
    if options.mode not in ("random", "grid"):
        raise ValueError(f"starts must be 'random' or 'grid', got {options.mode!r}.")
    if options.mode == "random" and not 1 <= options.count <= MAX_RANDOM_STARTS:
        raise ValueError(
            f"random starts must be between 1 and {MAX_RANDOM_STARTS}, got {options.count}."
        )
    unknown = [law for law in options.laws if law not in LAWS]
    if unknown or not options.laws:
        raise ValueError(f"laws must be some of {', '.join(LAWS)}, got {options.laws}.")
    return {
        "scenario": scenario.to_dict(),
        "mode": options.mode,
        "count": int(options.count),
        "seed": int(options.seed),
        "rotation": options.rotation.strip(),
        "distance": options.distance.strip(),
        "laws": list(options.laws),
    }


@dataclass
class MapResult:
    """A computed map: initial_poses (N, 4, 4) oMc0; params (column → (N,)); axes
    [(name, values)] for a grid (row-major runs); results {law: BatchResult}; image (H, W, 3)
    BGR as render_map drew it; cell_px (N, 2) each run in the first law's panel."""

    initial_poses: np.ndarray
    params: dict[str, np.ndarray]
    axes: list[tuple[str, np.ndarray]]
    results: dict[str, BatchResult]
    image: np.ndarray
    cell_px: np.ndarray
    start_visible: np.ndarray  # (N,) bool: the start saw every mark
    elapsed_s: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def size(self) -> int:
        return len(self.initial_poses)

    @property
    def cancelled(self) -> bool:
        return any(r.cancelled for r in self.results.values())

    def next_failure(self, start: int, law: str, step: int = 1) -> int | None:
        """The next run after start (step = -1: before it, wrapping round) that `law` did
        not bring to convergence; None when there is none (or the law is not in the map)."""
        res = self.results.get(law)
        if res is None:
            return None
        bad = np.flatnonzero(res.status != "converged")
        if len(bad) == 0:
            return None
        if step > 0:
            later = bad[bad > start]
            return int(later[0] if len(later) else bad[0])
        earlier = bad[bad < start]
        return int(earlier[-1] if len(earlier) else bad[-1])


def result_from_payload(payload: dict[str, Any], elapsed_s: float, notes: list[str]) -> MapResult:
    """The child's "done" payload as a MapResult."""
    results = {}
    for law, r in payload["results"].items():
        n = len(r["status"])
        results[law] = BatchResult(
            law=law,
            status=np.asarray(r["status"]),
            iterations=np.asarray(r["iterations"]),
            final_max_error_px=np.asarray(r["final_max_error_px"]),
            min_margin_px=np.asarray(r["min_margin_px"]),
            path_length_m=np.asarray(r["path_length_m"]),
            final_pose=np.full((n, 4, 4), np.nan),  # not sent back: the map does not use it
            cancelled=bool(r["cancelled"]),
        )
    return MapResult(
        initial_poses=np.asarray(payload["initial_poses"]),
        params={k: np.asarray(v) for k, v in payload["params"].items()},
        axes=[(name, np.asarray(values)) for name, values in payload["axes"]],
        results=results,
        image=payload["image"],
        cell_px=np.asarray(payload["cell_px"]),
        start_visible=np.asarray(payload["start_visible"], dtype=bool),
        elapsed_s=elapsed_s,
        notes=list(notes),
    )


@dataclass(frozen=True)
class JobState:
    """Where a job is: phase (waiting, starting, computing, done, cancelled, error),
    fraction done in [0, 1], a one-line text, the result once there is one."""

    phase: str
    fraction: float
    text: str
    result: MapResult | None = None

    @property
    def finished(self) -> bool:
        return self.phase in ("done", "cancelled", "error")


class MapJob:
    """A map computing in a child process, followed from this object's own thread."""

    def __init__(self, job: dict[str, Any], notes: list[str] | None = None) -> None:
        self.job = job
        self.notes = list(notes or [])
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self._state = JobState("waiting", 0.0, "waiting for a free worker")
        self._laws = list(job["laws"])
        self._thread = threading.Thread(target=self._run, name="vs25-map", daemon=True)
        self._thread.start()

    def state(self) -> JobState:
        with self._lock:
            return self._state

    def cancel(self) -> None:
        """Ask the child to stop (the runs still going become "cancelled")."""
        self._cancel.set()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the job's thread; True when it has ended."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _set(self, phase: str, fraction: float, text: str, result: MapResult | None = None):
        with self._lock:
            self._state = JobState(phase, fraction, text, result)

    def _run(self) -> None:
        while not _WORKERS.acquire(timeout=0.1):
            if self._cancel.is_set():
                self._set("cancelled", 0.0, "cancelled before it started")
                return
        try:
            self._follow()
        except Exception as exc:  # the job's thread never dies silently
            log.exception("convergence map failed")
            self._set("error", 0.0, f"{type(exc).__name__}: {exc}")
        finally:
            _WORKERS.release()

    def _follow(self) -> None:
        self._set("starting", 0.0, "starting the worker process")
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-m", "app.map_worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=_child_env(),
        )
        messages: queue.SimpleQueue[tuple | None] = queue.SimpleQueue()
        reader = threading.Thread(target=_read_all, args=(proc.stdout, messages), daemon=True)
        reader.start()
        cancelled_at: float | None = None
        try:
            proc.stdin.write(pickle.dumps(self.job, protocol=pickle.HIGHEST_PROTOCOL))
            proc.stdin.flush()
            while True:
                if self._cancel.is_set() and cancelled_at is None:
                    cancelled_at = time.monotonic()
                    _write_quietly(proc.stdin, b"x")
                try:
                    message = messages.get(timeout=0.1)
                except queue.Empty:
                    if (
                        cancelled_at is not None
                        and time.monotonic() - cancelled_at > CANCEL_GRACE_S
                    ):
                        self._set("cancelled", 0.0, "cancelled (the worker was stopped)")
                        return
                    continue
                if message is None:  # the child's stdout closed before it said "done"
                    code = proc.wait(timeout=5.0)
                    self._set("error", 0.0, f"the worker process ended (exit code {code})")
                    return
                if self._handle(message, time.perf_counter() - t0):
                    return
        finally:
            _write_quietly(proc.stdin, b"", close=True)
            try:
                proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=1.0)

    def _handle(self, message: tuple, elapsed_s: float) -> bool:
        """Take one message from the child; True once the job has ended."""
        kind = message[0]
        if kind == "progress":
            _, law, iteration, finished, total = message
            i = self._laws.index(law) if law in self._laws else 0
            fraction = (i + finished / max(total, 1)) / len(self._laws)
            self._set(
                "computing",
                fraction,
                f"{law}: {finished}/{total} runs done, image {iteration} ({elapsed_s:.1f} s)",
            )
            return False
        if kind == "error":
            self._set("error", 0.0, str(message[1]))
            return True
        result = result_from_payload(message[1], elapsed_s, self.notes)
        if result.cancelled or self._cancel.is_set():
            self._set("cancelled", 1.0, f"cancelled after {elapsed_s:.1f} s", result)
        elif not result.results:
            self._set("cancelled", 0.0, "cancelled before the first law finished")
        else:
            self._set("done", 1.0, f"{result.size} starts in {elapsed_s:.1f} s", result)
        return True


def _child_env() -> dict[str, str]:
    """The environment of the worker: this one, with the project on PYTHONPATH (so that
    `python -m app.map_worker` imports the same app and vs25 as the lab)."""
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    return env


def _read_all(stream: BinaryIO, messages: queue.SimpleQueue) -> None:
    """Every frame of the child's stdout into messages, then None."""
    try:
        while (message := read_frame(stream)) is not None:
            messages.put(message)
    except Exception:  # a broken frame: the job ends with an error
        log.exception("convergence map: unreadable message from the worker")
    messages.put(None)


def _write_quietly(stream: BinaryIO, data: bytes, close: bool = False) -> None:
    """Write (and maybe close) the child's stdin; a child already gone is no error."""
    try:
        if data:
            stream.write(data)
            stream.flush()
        if close:
            stream.close()
    except (BrokenPipeError, OSError, ValueError):
        pass


def status_legend() -> str:
    """The map's colours as one markdown line of HTML swatches."""
    items = []
    for word, (b, g, r) in STATUS_COLOURS.items():
        swatch = f"<span style='color:#{r:02x}{g:02x}{b:02x}'>■</span>"
        items.append(f"{swatch} {word}")
    return " · ".join(items)
