"""`vs25 sweep`: the paper's claim over the task space — many starts and/or calibration
errors, every law, batched (vs25/batch.py); a CSV row per run and law, a PNG map with one
colour per status, the convergence rate per law.

    vs25 sweep --random 10000 --out sweep/                      # the half space, exact calibration
    vs25 sweep --random 2000 --focal-error 20 --principal-error 20 --out sweep-calib/
    vs25 sweep --grid rotation_deg=-180:180:37 --grid distance_m=0.15:0.6:10 --out map/
    vs25 sweep --grid focal_percent=-40:40:9 --grid principal_px=-40:40:9 --out calib/
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from vs25.batch import BatchInput, BatchProgress, BatchResult, make_batch, run_laws
from vs25.control import LAWS
from vs25.errors import InputError
from vs25.presets import load_scenario
from vs25.sampling import optical_axis_poses, random_visible_poses
from vs25.scenario import Scenario

GRID_AXES = {
    "rotation_deg": "turn about the desired optical axis [deg]",
    "distance_m": "distance along the desired optical axis to the board [m]",
    "focal_percent": "controller's focal length error [%]",
    "principal_px": "controller's principal point offset, both axes [px]",
    "d_star_guess": "controller's d* [m]",
}
# BGR colours of the map, one per status word (and starts that do not see every mark).
STATUS_COLOURS = {
    "converged": (80, 175, 76),
    "features_left_image": (0, 140, 255),
    "max_iterations": (0, 215, 255),
    "diverged": (40, 40, 220),
    "singular": (160, 60, 150),
    "estimation_failed": (50, 90, 140),
    "cancelled": (200, 200, 200),
    "start_not_visible": (235, 235, 235),
}


@dataclass(frozen=True)
class Axis:
    """One grid axis: name (a GRID_AXES key) and its values (K,)."""

    name: str
    values: np.ndarray


def parse_axis(spec: str) -> Axis:
    """NAME=START:STOP:COUNT (COUNT evenly spaced values, both ends included)."""
    name, sep, rng = spec.partition("=")
    if not sep or name not in GRID_AXES:
        raise InputError(
            f"--grid takes NAME=START:STOP:COUNT with NAME one of {', '.join(GRID_AXES)}; "
            f"got {spec!r}."
        )
    parts = rng.split(":")
    try:
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise InputError(f"--grid {name}: use START:STOP:COUNT, got {rng!r}.") from None
    if len(parts) != 3 or count < 1 or not np.isfinite([start, stop]).all():
        raise InputError(f"--grid {name}: COUNT must be ≥ 1 and the ends finite, got {rng!r}.")
    return Axis(name, np.linspace(start, stop, count))


@dataclass(frozen=True)
class SweepPlan:
    """The runs of a sweep: the batch, each run's parameters (column → (N,)), and for a
    grid its axes (the runs in row-major order over them)."""

    batch: BatchInput
    params: dict[str, np.ndarray]
    axes: tuple[Axis, ...]


def plan_grid(scenario: Scenario, axes: list[Axis]) -> SweepPlan:
    """A full grid over one or two axes; the other parameters stay the scenario's."""
    if not 1 <= len(axes) <= 2 or len({a.name for a in axes}) != len(axes):
        raise InputError("--grid takes one or two different axes.")
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    cols = {a.name: m.ravel() for a, m in zip(axes, mesh, strict=True)}
    n = mesh[0].size
    cdMo = np.linalg.inv(scenario.desired_pose)
    own_distance = float(cdMo[:3, 2] @ cdMo[:3, 3]) / float(cdMo[2, 2])
    rot = cols.get("rotation_deg", np.zeros(n))
    dist = cols.get("distance_m", np.full(n, own_distance))
    if "rotation_deg" in cols or "distance_m" in cols:
        poses = np.stack(
            [optical_axis_poses(scenario, [r], [d])[0, 0] for r, d in zip(rot, dist, strict=True)]
        )
    else:
        poses = None
    calib = "focal_percent" in cols or "principal_px" in cols
    pct = cols.get("focal_percent", np.zeros(n))
    if (pct <= -100).any():
        raise InputError("focal_percent must be > -100.")
    off = cols.get("principal_px", np.zeros(n))
    batch = make_batch(
        scenario,
        initial_poses=poses,
        focal_scale=1.0 + pct / 100.0 if calib else None,
        principal_offset_px=np.stack([off, off], axis=1) if calib else None,
        d_star_guess=cols.get("d_star_guess"),
    )
    return SweepPlan(batch, cols, tuple(axes))


def plan_random(
    scenario: Scenario,
    count: int,
    seed: int,
    focal_error_percent: float = 0.0,
    principal_error_px: float = 0.0,
    dstar_range: tuple[float, float] | None = None,
) -> SweepPlan:
    """count random starts (vs25.sampling.random_visible_poses); with errors, each run's
    controller gets f × (1 + U(±focal_error_percent)/100), a principal point shifted by
    U(±principal_error_px) on each axis, and d* ~ U(dstar_range)."""
    if focal_error_percent < 0 or focal_error_percent >= 100 or principal_error_px < 0:
        raise InputError("--focal-error must be in [0, 100) and --principal-error ≥ 0.")
    rng = np.random.default_rng(seed)
    poses = random_visible_poses(rng, scenario, count)
    pct = rng.uniform(-focal_error_percent, focal_error_percent, count)
    off = rng.uniform(-principal_error_px, principal_error_px, (count, 2))
    calib = focal_error_percent > 0 or principal_error_px > 0
    d_star = None
    if dstar_range is not None:
        lo, hi = dstar_range
        if not 0 < lo <= hi:
            raise InputError(f"--dstar-range must be 0 < MIN ≤ MAX, got {lo:g}:{hi:g}.")
        d_star = rng.uniform(lo, hi, count)
    batch = make_batch(
        scenario,
        initial_poses=poses,
        focal_scale=1.0 + pct / 100.0 if calib else None,
        principal_offset_px=off if calib else None,
        d_star_guess=d_star,
    )
    params = {"focal_percent": pct, "principal_u_px": off[:, 0], "principal_v_px": off[:, 1]}
    return SweepPlan(batch, params, ())


def start_visible(batch: BatchInput) -> np.ndarray:
    """(N,) every mark in front of the camera and inside the image at the start."""
    from vs25.sampling import _visible  # the sampler's own test, shared

    return _visible(batch.scenario.camera, batch.initial_poses, batch.scenario.target_points)


def write_csv(path: Path, plan: SweepPlan, results: dict[str, BatchResult]) -> None:
    """One row per run and law: parameters, camera start in O, status and the measures."""
    b = plan.batch
    visible = start_visible(b)
    eye = b.initial_poses[:, :3, 3]
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(
            ["run", "law", *plan.params, "d_star_guess_m", "x_m", "y_m", "z_m",
             "start_visible", "status", "iterations", "final_max_error_px",
             "min_margin_px", "path_length_m"]
        )  # fmt: skip
        for law, res in results.items():
            for i in range(b.size):
                writer.writerow(
                    [i, law, *(f"{v[i]:.6g}" for v in plan.params.values()),
                     f"{b.d_star_guess[i]:.6g}", *(f"{c:.6g}" for c in eye[i]),
                     int(visible[i]), res.status[i], int(res.iterations[i]),
                     f"{res.final_max_error_px[i]:.6g}", f"{res.min_margin_px[i]:.6g}",
                     f"{res.path_length_m[i]:.6g}"]
                )  # fmt: skip


def map_labels(plan: SweepPlan, result: BatchResult) -> np.ndarray:
    """(N,) the map's word for each run: its status, or start_not_visible."""
    labels = result.status.astype(object).copy()
    labels[~start_visible(plan.batch)] = "start_not_visible"
    return labels.astype(str)


def summarise(labels: np.ndarray) -> tuple[float, dict[str, int]]:
    """The convergence rate among the starts that saw every mark, and how many runs ended
    with each word, from map_labels (N,)."""
    words, n = np.unique(labels, return_counts=True)
    counts = {str(w): int(c) for w, c in zip(words, n, strict=True)}
    started = len(labels) - counts.get("start_not_visible", 0)
    return (counts.get("converged", 0) / started if started else float("nan")), counts


def outcome_line(law: str, labels: np.ndarray, bold: bool = False) -> str:
    """ "law: R % converged (other words and counts)" for a printout or the app."""
    rate, counts = summarise(labels)
    others = ", ".join(f"{w} {c}" for w, c in counts.items() if w != "converged")
    name = f"**{law}**" if bold else law
    return f"{name}: {100.0 * rate:.1f} % converged" + (f" ({others})" if others else "")


_PANEL = 360  # panel size [px]
_HEAD = 30  # a panel's title row [px]
PANEL_STRIDE_PX = _PANEL + 10  # from one law's panel to the next [px]
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _panel_grid(plan: SweepPlan, labels: np.ndarray) -> np.ndarray:
    shape = tuple(len(a.values) for a in plan.axes)
    rows, cols = (shape[0], 1) if len(shape) == 1 else shape
    cell = np.array([STATUS_COLOURS[w] for w in labels], np.uint8).reshape(rows, cols, 3)
    # rows = first axis (downwards), columns = second axis; nearest-neighbour scaling.
    img = cv2.resize(cell, (_PANEL, _PANEL), interpolation=cv2.INTER_NEAREST)
    return img


def _panel_scatter(plan: SweepPlan, labels: np.ndarray) -> np.ndarray:
    img = np.full((_PANEL, _PANEL, 3), 255, np.uint8)
    eye = plan.batch.initial_poses[:, :3, 3]
    r = max(float(np.abs(eye[:, :2]).max()), 1e-6) * 1.05
    uv = np.round((eye[:, :2] / r * 0.5 + 0.5) * (_PANEL - 1)).astype(int)
    for word in STATUS_COLOURS:  # converged first, failures drawn over it
        for u, v in uv[labels == word]:
            cv2.circle(img, (int(u), int(v)), 2, STATUS_COLOURS[word], -1)
    cv2.putText(img, f"top view, +-{r:.2f} m", (5, _PANEL - 8), _FONT, 0.4, (90, 90, 90), 1)
    return img


def cell_centres_px(plan: SweepPlan) -> np.ndarray:
    """(N, 2) where each run sits in render_map's image (u, v) [px], in its first panel;
    the panel of law k is PANEL_STRIDE_PX × k to the right (for the app's cell marker)."""
    if plan.axes:
        shape = tuple(len(a.values) for a in plan.axes)
        rows, cols = (shape[0], 1) if len(shape) == 1 else shape
        r, c = np.divmod(np.arange(rows * cols), cols)
        uv = np.stack([(c + 0.5) * _PANEL / cols, (r + 0.5) * _PANEL / rows], axis=1)
    else:  # as _panel_scatter places the starts
        eye = plan.batch.initial_poses[:, :3, 3]
        r = max(float(np.abs(eye[:, :2]).max()), 1e-6) * 1.05
        uv = np.round((eye[:, :2] / r * 0.5 + 0.5) * (_PANEL - 1))
    return uv + np.array([0.0, _HEAD])


def render_map(plan: SweepPlan, results: dict[str, BatchResult]) -> np.ndarray:
    """The map (BGR image): one panel per law side by side — grid cells (first axis down,
    second across) or, for random starts, the camera's start seen from behind the board
    (x right, y down, in O) — each dot or cell coloured by status; a legend below."""
    panels = []
    for law, res in results.items():
        labels = map_labels(plan, res)
        panel = _panel_grid(plan, labels) if plan.axes else _panel_scatter(plan, labels)
        head = np.full((30, _PANEL, 3), 255, np.uint8)
        rate = 100.0 * summarise(labels)[0]
        cv2.putText(head, f"{law}: {rate:.1f} % converged", (5, 21), _FONT, 0.55, (0, 0, 0), 1)
        panels.append(np.vstack([head, panel]))
        panels.append(np.full((panels[-1].shape[0], 10, 3), 255, np.uint8))
    body = np.hstack(panels[:-1])
    lines = []
    if plan.axes:
        a = plan.axes[0]
        lines.append(f"down: {a.name} {a.values[0]:g} .. {a.values[-1]:g}")
        if len(plan.axes) == 2:
            b = plan.axes[1]
            lines.append(f"across: {b.name} {b.values[0]:g} .. {b.values[-1]:g}")
    # Legend entries flow into as many rows as the width needs (one law's panel is narrow).
    width = body.shape[1]
    places, u, row = [], 5, 0
    for word in STATUS_COLOURS:
        step = 24 + 8 * len(word)
        if u > 5 and u + step > width:
            u, row = 5, row + 1
        places.append((u, 24 * row))
        u += step
    top = 24 * (row + 1) + 6
    legend = np.full((top + 20 * len(lines), width, 3), 255, np.uint8)
    for (word, colour), (u, v) in zip(STATUS_COLOURS.items(), places, strict=True):
        cv2.rectangle(legend, (u, v + 8), (u + 14, v + 22), colour, -1)
        cv2.rectangle(legend, (u, v + 8), (u + 14, v + 22), (120, 120, 120), 1)
        cv2.putText(legend, word, (u + 18, v + 20), _FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for i, text in enumerate(lines):
        cv2.putText(legend, text, (5, top + 15 + 20 * i), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([body, legend])


class ProgressBar:
    """A plain-text progress bar on stderr: law, runs finished, image."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self._law = None

    def __call__(self, p: BatchProgress) -> None:
        if self._law is not None and p.law != self._law:
            self.stream.write("\n")
        self._law = p.law
        filled = int(30 * p.finished / max(p.total, 1))
        self.stream.write(
            f"\r{p.law:>5} [{'#' * filled}{'.' * (30 - filled)}] "
            f"{p.finished}/{p.total} runs done, image {p.iteration}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self._law is not None:
            self.stream.write("\n")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register `vs25 sweep` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "sweep", help="sweep starts and/or calibration errors for every law: CSV + PNG map"
    )
    p.add_argument("--scenario", default="paper", help="the base scenario (default: paper)")
    p.add_argument("--laws", default=",".join(LAWS), help="comma-separated (default: all)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--random", type=int, metavar="N", help="N random visible starts")
    what.add_argument(
        "--grid", action="append", metavar="NAME=START:STOP:COUNT",
        help=f"a grid axis (once or twice); NAME in {', '.join(GRID_AXES)}",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="random starts' seed (default: 0)")
    p.add_argument("--focal-error", type=float, default=0.0, metavar="PERCENT",
                   help="random mode: focal error uniform in ±PERCENT")  # fmt: skip
    p.add_argument("--principal-error", type=float, default=0.0, metavar="PX",
                   help="random mode: principal point error uniform in ±PX per axis")  # fmt: skip
    p.add_argument("--dstar-range", metavar="MIN:MAX", help="random mode: d* guess uniform [m]")
    p.add_argument("--unbounded", action="store_true",
                   help="marks outside the image count as seen (the law alone)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set max_iterations=500")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("sweep"), help="directory (default: sweep)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _plan(args: argparse.Namespace, scenario: Scenario) -> SweepPlan:
    if args.grid:
        return plan_grid(scenario, [parse_axis(g) for g in args.grid])
    count = 1000 if args.random is None else args.random
    dstar = None
    if args.dstar_range is not None:
        try:
            lo, hi = (float(v) for v in args.dstar_range.split(":"))
        except ValueError:
            raise InputError(f"--dstar-range takes MIN:MAX, got {args.dstar_range!r}.") from None
        dstar = (lo, hi)
    return plan_random(scenario, count, args.seed, args.focal_error, args.principal_error, dstar)


def run(args: argparse.Namespace) -> int:
    """Run the sweep the parsed options describe; 0 on success, 2 on a bad option."""
    from app.cli import _parse_set  # the run subcommand's --set syntax

    try:
        laws = [w.strip() for w in args.laws.split(",") if w.strip()]
        unknown = [w for w in laws if w not in LAWS]
        if unknown or not laws:
            raise InputError(f"--laws takes some of {', '.join(LAWS)}; got {args.laws!r}.")
        scenario = load_scenario(args.scenario, _parse_set(args.set))
        plan = _plan(args, scenario)
        bar = None if args.quiet else ProgressBar()
        t0 = time.perf_counter()
        results = run_laws(plan.batch, laws, field_of_view=not args.unbounded, progress=bar)
        elapsed = time.perf_counter() - t0
        if bar is not None:
            bar.close()
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(args.out / "sweep.csv", plan, results)
        if not cv2.imwrite(str(args.out / "sweep.png"), render_map(plan, results)):
            raise OSError(f"could not write {args.out / 'sweep.png'}")
    except (ValueError, OSError) as exc:
        print(f"vs25: error: {exc}", file=sys.stderr)
        return 2
    n = plan.batch.size
    print(f"{n} runs × {len(laws)} laws in {elapsed:.1f} s → {args.out}/sweep.csv, sweep.png")
    for law, res in results.items():
        print(outcome_line(law, map_labels(plan, res)))
    return 0
