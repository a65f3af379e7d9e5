"""Server-side cost of one lab frame, and the frame rate the labs sustain with 1 and 5 clients.

    python benchmarks/bench_app.py [--json] [--robot panda] [--seconds 3]

Part 1 times each piece of a frame on the paper run after 40 images (a real viser server,
no browser), with `measurement = ideal` and `image`: one processed image (the simulation's
step: with `image`, rendering the camera image, extracting and tracking the marks, then
estimation and control), the arm's kinematics (mesh placements), drawing the 640×480
virtual image (with `image`, over the rendered one), the scene updates (frustum with its
JPEG image, trajectory, arm meshes), the decomposition ghosts, the plot update and the
live numbers (computed at most 5 times a second, not every frame). frame_total_ms counts
one processed image per frame (the loop processes dt × speed worth of images a frame:
one every third frame at speed 1, dt = 0.1 s).
Part 2 connects N headless websocket clients (each gets its own lab, as a browser tab
would), runs every lab at once with a slow gain (so that the run lasts) and counts the
frames each lab's loop pushes per second; with one client also with `measurement = image`.
Part 3: one client's frames per second (the paper running at speed 0.2) before and while its
Map tab computes 10 000 random starts × 3 laws (`--map-starts`) in a child process.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import numpy as np
import viser

from app.decomposition_view import DecompositionGhosts, ghosts
from app.image_pane import Board, ImageLayers, draw_virtual_image
from app.lab import LabServer
from app.numbers_panel import numbers_markdown
from app.plots import LabPlots, PlotHistory
from app.scene import LabScene
from app.session import FRUSTUM_IMAGE_SIZE, LabConfig
from app.settings import FREE_CAMERA, preset_scenario
from vs25.diagnostics import panel
from vs25.lie import inverse
from vs25.simulation import Simulation


def _time(fn, repeat: int = 200) -> float:
    """Median wall time of fn() in milliseconds."""
    fn()
    samples = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(samples)


def frame_costs(robot: str | None, measurement: str = "ideal") -> dict[str, float]:
    """Median milliseconds of each part of one frame (40 images into the paper run)."""
    import cv2

    from app.carriers import make_carrier

    scenario = preset_scenario("paper", robot or FREE_CAMERA).with_changes(measurement=measurement)
    sim = Simulation(scenario, make_carrier(scenario))
    history = PlotHistory(len(scenario.target_points), scenario.reference_point)
    step_s = []
    for _ in range(40):
        t = time.perf_counter()
        step = sim.step()
        step_s.append(time.perf_counter() - t)
        history.append(step)
    last = sim.steps[-1]
    board = Board.around(scenario.target_points, scenario.mark_radius)
    trails = np.array([s.points_px for s in sim.steps])
    layers = ImageLayers(sim.desired_px, trails, last.points_px, scenario.reference_point, "k")
    rendered = sim.last_image  # None with ideal measurement
    server = viser.ViserServer(port=0, verbose=False)
    try:
        scene = LabScene(server.scene)
        wMo = getattr(sim.carrier, "wMo", None)
        scene.set_task(
            np.eye(4) if wMo is None else wMo, board, scenario.camera, scenario.desired_pose
        )
        plots = LabPlots(server.gui, len(scenario.target_points))
        out: dict[str, float] = {"image_step_ms": 1000.0 * statistics.median(step_s[1:])}
        geoms = None
        if robot is not None:
            from robots.geometry import geometry_placements

            arm = sim.carrier.arm
            geoms = geometry_placements(arm, last.q, "collision")
            scene.set_arm(robot, geoms)
            out["kinematics_ms"] = _time(lambda: geometry_placements(arm, last.q, "collision"))
        else:
            out["kinematics_ms"] = _time(sim.carrier.camera_pose)
        out["image_draw_ms"] = _time(
            lambda: draw_virtual_image(scenario.camera, last.pose, board, layers, rendered)
        )
        img = draw_virtual_image(scenario.camera, last.pose, board, layers, rendered)
        small = cv2.resize(img, FRUSTUM_IMAGE_SIZE, interpolation=cv2.INTER_AREA)
        gui_image = server.gui.add_image(img, format="jpeg", jpeg_quality=85)

        def scene_update() -> None:
            gui_image.image = img
            scene.update_camera(last.pose, scenario.camera, small)
            scene.update_trajectory(np.array([s.pose[:3, 3] for s in sim.steps]))
            if geoms is not None:
                scene.update_arm(geoms)

        out["scene_update_ms"] = _time(scene_update, 100)
        view = DecompositionGhosts(server.scene)
        view.set_task(np.array([0.05, 0.05]), scenario.camera)
        centre = (inverse(scenario.desired_pose) @ np.array([0.0, 0.0, 0.0, 1.0]))[:3]
        wMo = scene.wMo
        out["ghosts_ms"] = _time(
            lambda: view.update(wMo, ghosts(last.estimate, scenario.desired_pose, centre), True),
            100,
        )

        def plot_update() -> None:
            plots.shown = -1  # force a send
            plots.update(history)

        out["plot_update_ms"] = _time(plot_update, 100)
        out["frame_total_ms"] = sum(out.values())
        out["numbers_panel_ms"] = _time(
            lambda: numbers_markdown(panel(sim), last.estimate, last.k), 50
        )  # at most 5 times a second
        return out
    finally:
        server.stop()


def _drain(url: str, stop: threading.Event) -> None:
    """A headless client: reports a camera (viser calls on_client_connect after the first
    camera message, as from a browser), then reads every message until stopped."""
    import msgspec
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    camera = {
        "type": "ViewerCameraMessage",
        "wxyz": (1.0, 0.0, 0.0, 0.0),
        "position": (1.0, -1.0, 1.0),
        "fov": 0.9,
        "near": 0.01,
        "far": 100.0,
        "image_height": 800,
        "image_width": 1280,
        "look_at": (0.0, 0.0, 0.0),
        "up_direction": (0.0, 0.0, 1.0),
    }
    with connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None) as ws:
        ws.send(msgspec.msgpack.encode(camera))
        while not stop.is_set():
            try:
                ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except ConnectionClosed:
                return


def loop_rate(
    clients: int, robot: str | None, seconds: float, measurement: str = "ideal"
) -> dict[str, float]:
    """Frames per second each lab's loop pushes while every lab runs at once."""
    lab = LabServer(LabConfig(robot=robot, light_meshes=True), port=0)
    stop = threading.Event()
    url = f"ws://127.0.0.1:{lab.port}"
    threads = [
        threading.Thread(target=_drain, args=(url, stop), daemon=True) for _ in range(clients)
    ]
    try:
        for t in threads:
            t.start()
        sessions = lab.wait_for_sessions(clients, 60)
        for s in sessions:
            s.wait_for(lambda x: x.sim is not None and x.frames > 0, 30)
            s.controls.gain.value = 0.05  # a slow run: ~1000 images
            s.controls.measurement.value = measurement
        for s in sessions:
            s.wait_for(
                lambda x: (
                    x.status.word == "ready"
                    and x.scenario.gain == 0.05
                    and x.scenario.measurement == measurement
                ),
                30,
            )
            s.command("run")
        for s in sessions:
            s.wait_for(lambda x: x.running, 10)
        start = [s.frames for s in sessions]
        t0 = time.perf_counter()
        time.sleep(seconds)
        elapsed = time.perf_counter() - t0
        fps = [(s.frames - f0) / elapsed for s, f0 in zip(sessions, start, strict=True)]
        work = [1000.0 * statistics.median(s.frame_times_s) for s in sessions]
        still = sum(s.running for s in sessions)
        return {
            "clients": clients,
            "measurement": measurement,
            "fps_min": min(fps),
            "fps_mean": statistics.mean(fps),
            "frame_work_ms_median": statistics.median(work),
            "labs_still_running": still,
        }
    finally:
        stop.set()
        lab.stop()
        for t in threads:
            t.join(timeout=2.0)


def loop_rate_with_map(
    robot: str | None, seconds: float, starts: int = 10_000
) -> dict[str, float | int | str]:
    """One client's lab running live (the paper at speed 0.2), its frames per second before
    and while the Map tab computes `starts` random starts × 3 laws in a child process."""
    lab = LabServer(LabConfig(robot=robot, light_meshes=True), port=0)
    stop = threading.Event()
    client = threading.Thread(target=_drain, args=(f"ws://127.0.0.1:{lab.port}", stop))
    client.daemon = True
    try:
        client.start()
        (s,) = lab.wait_for_sessions(1, 60)
        s.wait_for(lambda x: x.sim is not None and x.frames > 0, 30)
        # A slow live run (the paper's 66 images in 33 s) whose map has the usual gain (a
        # gain of 0.05 would make every start of the map take ~1000 images).
        s.controls.speed.value = 0.2
        s.command("run")
        s.wait_for(lambda x: x.running, 10)

        def fps_over(window: float, until=lambda: False) -> float:
            f0, t0 = s.frames, time.perf_counter()
            while time.perf_counter() - t0 < window and not until():
                time.sleep(0.05)
            return (s.frames - f0) / (time.perf_counter() - t0)

        before = fps_over(seconds)
        s.map_tab.handles.count.value = starts
        s.map_tab.request("compute")
        s.wait_for(lambda x: x.map_tab.job is not None, 10)
        job = s.map_tab.job
        s.wait_for(lambda x: job.state().phase in ("computing", "done", "error"), 30)
        t0 = time.perf_counter()
        during = fps_over(25.0, lambda: job.state().finished or not s.running)
        map_s = time.perf_counter() - t0
        job.join(30)
        return {
            "starts": starts,
            "fps_before": before,
            "fps_while_map_computes": during,
            "map_phase": job.state().phase,
            "map_seconds": map_s,
            "still_running": int(s.running),
        }
    finally:
        stop.set()
        lab.stop()
        client.join(timeout=2.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--robot", default="panda", help="arm (none: free-flying camera)")
    p.add_argument("--seconds", type=float, default=3.0, help="measuring window per client count")
    p.add_argument(
        "--map-starts", type=int, default=10_000, help="random starts of the background map"
    )
    args = p.parse_args(argv)
    robot = None if args.robot == "none" else args.robot
    result = {
        "robot": robot,
        "frame_costs": {m: frame_costs(robot, m) for m in ("ideal", "image")},
        "loop": [
            loop_rate(1, robot, args.seconds),
            loop_rate(1, robot, args.seconds, "image"),
            loop_rate(5, robot, args.seconds),
        ],
        "map": loop_rate_with_map(robot, args.seconds, args.map_starts),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    costs = result["frame_costs"]
    print(f"one frame, server side ({robot or 'free-flying camera'}), median ms:")
    print(f"  {'':18s} {'ideal':>7s} {'image':>7s}")
    for k in costs["ideal"]:
        print(f"  {k:18s} {costs['ideal'][k]:7.3f} {costs['image'][k]:7.3f}")
    for r in result["loop"]:
        print(
            f"{r['clients']} client(s), {r['measurement']}: {r['fps_mean']:.1f} frames/s per "
            f"lab (min {r['fps_min']:.1f}), frame work {r['frame_work_ms_median']:.2f} ms, "
            f"{r['labs_still_running']} lab(s) still running"
        )
    m = result["map"]
    print(
        f"1 client while the Map tab computes {m['starts']} starts × 3 laws in a child "
        f"process: {m['fps_while_map_computes']:.1f} frames/s (before: {m['fps_before']:.1f}); "
        f"the map took {m['map_seconds']:.1f} s ({m['map_phase']})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
