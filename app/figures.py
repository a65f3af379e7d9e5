"""A run's export for slides: its JSON and CSV, and the paper's figures as PNG, drawn with
OpenCV from the run contract's run.json (no GUI; the web app calls the same functions).

Figures (Malis, Chaumette & Boudet 1998): uθ [deg] (Fig. 12), r = d/d* (Fig. 13), the
reference point's error [px] (Fig. 14), V [cm/s] and Ω [deg/s] (Fig. 15), every point's
error [px] (Fig. 16), the image trajectories (Fig. 17).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np

_W, _H = 800, 500  # figure size [px]
_MARGIN = (80, 30, 40, 60)  # left, right, top, bottom [px]
_XYZ = ((40, 39, 214), (44, 160, 44), (180, 119, 31))  # BGR of the x, y, z curves
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _palette(k: int) -> tuple[int, int, int]:
    """A distinct BGR colour for curve or point k."""
    hue = int((k * 47) % 180)
    bgr = cv2.cvtColor(np.uint8([[[hue, 200, 200]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


def _nice_ticks(lo: float, hi: float, count: int = 6) -> np.ndarray:
    span = hi - lo
    step = 10 ** math.floor(math.log10(span / count))
    for m in (1, 2, 5, 10):
        if span / (m * step) <= count:
            step *= m
            break
    return np.arange(math.ceil(lo / step) * step, hi + 1e-9 * step, step)  # none past hi


def line_plot(
    x: np.ndarray,
    curves: list[tuple[str, np.ndarray, tuple[int, int, int]]],
    title: str,
    ylabel: str,
    xlabel: str = "iteration",
) -> np.ndarray:
    """A (H, W, 3) BGR image of curves [(label, y (K,), colour)] against x (K,)."""
    img = np.full((_H, _W, 3), 255, np.uint8)
    left, right, top, bottom = _MARGIN
    pw, ph = _W - left - right, _H - top - bottom
    ys = np.concatenate([np.asarray(y, float)[np.isfinite(y)] for _, y, _ in curves] or [[0.0]])
    ylo, yhi = (float(ys.min()), float(ys.max())) if ys.size else (0.0, 1.0)
    if yhi - ylo < 1e-12:
        ylo, yhi = ylo - 1.0, yhi + 1.0
    pad = 0.05 * (yhi - ylo)
    ylo, yhi = ylo - pad, yhi + pad
    xlo, xhi = float(x[0]), float(max(x[-1], x[0] + 1))

    def to_px(xv: np.ndarray, yv: np.ndarray) -> np.ndarray:
        u = left + (xv - xlo) / (xhi - xlo) * pw
        v = top + (yhi - yv) / (yhi - ylo) * ph
        return np.stack([u, v], axis=-1)

    for t in _nice_ticks(ylo, yhi):
        v = round(to_px(np.array([xlo]), np.array([t]))[0, 1])
        cv2.line(img, (left, v), (left + pw, v), (230, 230, 230), 1)
        cv2.putText(img, f"{t:g}", (5, v + 4), _FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    for t in _nice_ticks(xlo, xhi):
        u = round(to_px(np.array([t]), np.array([ylo]))[0, 0])
        cv2.line(img, (u, top + ph), (u, top + ph + 5), (60, 60, 60), 1)
        cv2.putText(img, f"{t:g}", (u - 10, top + ph + 20), _FONT, 0.4, (60, 60, 60), 1)
    cv2.rectangle(img, (left, top), (left + pw, top + ph), (60, 60, 60), 1)
    for _, y, colour in curves:
        y = np.asarray(y, float)
        ok = np.isfinite(y)
        pts = to_px(np.asarray(x, float)[ok], y[ok])
        if len(pts) > 1:
            cv2.polylines(img, [np.round(pts).astype(np.int32)], False, colour, 2, cv2.LINE_AA)
    cv2.putText(img, title, (left, 25), _FONT, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, ylabel, (5, 25), _FONT, 0.45, (60, 60, 60), 1, cv2.LINE_AA)
    cv2.putText(img, xlabel, (left + pw - 70, _H - 15), _FONT, 0.45, (60, 60, 60), 1)
    for i, (label, _, colour) in enumerate(curves[:16]):  # the legend, top right
        u, v = left + pw - 110 - 110 * (i // 8), top + 18 + 18 * (i % 8)
        cv2.line(img, (u, v - 4), (u + 20, v - 4), colour, 2)
        cv2.putText(img, label, (u + 25, v), _FONT, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def trajectory_plot(points_px: np.ndarray, desired_px: np.ndarray, camera: dict) -> np.ndarray:
    """Fig. 17: every point's image trajectory points_px (K, n, 2) in the image rectangle,
    the start (circle) and the desired pixel (cross)."""
    w, h = int(camera["width"]), int(camera["height"])
    s = min((_W - 60) / w, (_H - 60) / h)
    img = np.full((_H, _W, 3), 255, np.uint8)
    ox, oy = (_W - s * w) / 2, 40

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.round(np.stack([ox + s * p[..., 0], oy + s * p[..., 1]], -1)).astype(np.int32)

    cv2.rectangle(img, tuple(to_px(np.zeros(2))), tuple(to_px(np.array([w, h]))), (0, 0, 0), 1)
    for j in range(points_px.shape[1]):
        colour = _palette(j)
        track = points_px[:, j]
        track = track[np.isfinite(track).all(axis=1)]
        if len(track) > 1:
            cv2.polylines(img, [to_px(track)], False, colour, 2, cv2.LINE_AA)
        if len(track):
            cv2.circle(img, tuple(to_px(track[0])), 5, colour, 2)
        cv2.drawMarker(img, tuple(to_px(desired_px[j])), colour, cv2.MARKER_CROSS, 12, 2)
        cv2.putText(img, str(j), tuple(to_px(desired_px[j]) + 6), _FONT, 0.4, colour, 1)
    cv2.putText(
        img, "image trajectories (o start, + desired)", (int(ox), 25), _FONT, 0.6, (0, 0, 0), 1
    )
    return img


def _array(log: dict, key: str, width: int) -> np.ndarray:
    """log[key] as (K, width) floats, null entries → NaN."""
    rows = [[np.nan] * width if r is None else r for r in log.get(key, [])]
    a = np.array([[np.nan if v is None else v for v in np.ravel(r)] for r in rows], float)
    return a.reshape(len(rows), width) if len(rows) else np.zeros((0, width))


def write_figures(result_json: dict, directory: str | Path) -> list[Path]:
    """The paper-style figures of a run (the run contract's dict) as PNG files in directory;
    returns their paths. Missing estimates (null) leave gaps in the curves."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    log = result_json["log"]
    sc = result_json["scenario"]
    K = len(log["max_error_px"])
    x = np.arange(K, dtype=float)
    pts = np.array(
        [[[np.nan if v is None else v for v in p] for p in im] for im in log["points_px"]], float
    )
    n = pts.shape[1] if pts.ndim == 3 else len(sc["target_points"])
    desired = np.asarray(result_json.get("desired_px") or (pts[0] if K else []), float)
    err = pts - desired[None] if K else np.zeros((0, n, 2))
    ref = int(sc["reference_point"])
    thetau = _array(log, "thetau_deg", 3)
    r = _array(log, "r", 1)[:, 0]
    v = _array(log, "v", 3) * 100.0
    w = np.degrees(_array(log, "omega", 3))
    xyz = ("x", "y", "z")
    name = f"{sc.get('name', 'run')} [{sc.get('law', '')}]"
    figures = {
        "fig12_thetau.png": line_plot(
            x,
            [(f"u{a} theta", thetau[:, i], _XYZ[i]) for i, a in enumerate(xyz)],
            f"{name}: rotation u theta (Fig. 12)",
            "deg",
        ),
        "fig13_r.png": line_plot(x, [("r", r, _XYZ[2])], f"{name}: r = d/d* (Fig. 13)", "r"),
        "fig14_reference_error.png": line_plot(
            x,
            [("u", err[:, ref, 0], _XYZ[0]), ("v", err[:, ref, 1], _XYZ[1])],
            f"{name}: point {ref}'s error (Fig. 14)",
            "px",
        ),
        "fig15_velocity.png": np.vstack(
            [
                line_plot(
                    x,
                    [(f"V{a}", v[:, i], _XYZ[i]) for i, a in enumerate(xyz)],
                    f"{name}: V (Fig. 15)",
                    "cm/s",
                ),
                line_plot(
                    x,
                    [(f"W{a}", w[:, i], _XYZ[i]) for i, a in enumerate(xyz)],
                    f"{name}: Omega (Fig. 15)",
                    "deg/s",
                ),
            ]
        ),
        "fig16_point_errors.png": line_plot(
            x,
            [(f"{c}{j}", err[:, j, i], _palette(j)) for j in range(n) for i, c in enumerate("uv")],
            f"{name}: every point's error (Fig. 16)",
            "px",
        ),
        "fig17_image_trajectories.png": trajectory_plot(pts, desired, sc["camera"]),
    }
    paths = []
    for filename, img in figures.items():
        path = out / filename
        if not cv2.imwrite(str(path), img):
            raise OSError(f"could not write {path}")
        paths.append(path)
    return paths


def write_run_files(result_json: dict, directory: str | Path) -> list[Path]:
    """run.json (the contract) and run.csv (one row per image: k, t, camera position in O,
    V [m/s], Ω [rad/s], θu [deg], r, errors [px], every point's pixel) in directory."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "run.json"
    json_path.write_text(json.dumps(result_json), encoding="utf-8")
    log = result_json["log"]
    n = len(result_json["scenario"]["target_points"])
    header = ["k", "t_s", "x_m", "y_m", "z_m", "vx", "vy", "vz", "wx", "wy", "wz"]
    header += ["thetau_x_deg", "thetau_y_deg", "thetau_z_deg", "r"]
    header += ["ref_error_u_px", "ref_error_v_px", "max_error_px"]
    header += [f"{c}{j}_px" for j in range(n) for c in "uv"]
    csv_path = out / "run.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(len(log["max_error_px"])):
            thetau = log["thetau_deg"][k] or [None] * 3
            row = [k, log["t"][k] if "t" in log else None]
            row += [p[3] for p in log["pose"][k][:3]]
            row += log["v"][k] + log["omega"][k] + list(thetau) + [log["r"][k]]
            row += log["ref_error_px"][k] + [log["max_error_px"][k]]
            row += [c for p in log["points_px"][k] for c in p]
            writer.writerow(["" if v is None else v for v in row])
    return [json_path, csv_path]
