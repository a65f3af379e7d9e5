"""Server-side cost of one lab frame, and the frame rate the labs sustain with 1 and 5 clients.

    python benchmarks/bench_app.py [--json] [--robot panda] [--seconds 3]

Part 1 times each piece of a frame on the paper run after 40 images (a real viser server,
no browser): the arm's kinematics (mesh placements), drawing the 640×480 virtual image,
the scene updates (frustum with its JPEG image, trajectory, arm meshes) and the plot update.
Part 2 connects N headless websocket clients (each gets its own lab, as a browser tab
would), runs every lab at once with a slow gain (so that the run lasts) and counts the
frames each lab's loop pushes per second.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import numpy as np
import viser

from app.image_pane import Board, ImageLayers, draw_virtual_image
from app.lab import LabServer
from app.plots import LabPlots, PlotHistory
from app.scene import LabScene
from app.session import FRUSTUM_IMAGE_SIZE, LabConfig
from app.settings import FREE_CAMERA, preset_scenario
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


def frame_costs(robot: str | None) -> dict[str, float]:
    """Median milliseconds of each part of one frame (40 images into the paper run)."""
    import cv2

    from app.carriers import make_carrier

    scenario = preset_scenario("paper", robot or FREE_CAMERA)
    sim = Simulation(scenario, make_carrier(scenario))
    history = PlotHistory(len(scenario.target_points), scenario.reference_point)
    for _ in range(40):
        history.append(sim.step())
    last = sim.steps[-1]
    board = Board.around(scenario.target_points)
    trails = np.array([s.points_px for s in sim.steps])
    layers = ImageLayers(sim.desired_px, trails, last.points_px, scenario.reference_point, "k")
    server = viser.ViserServer(port=0, verbose=False)
    try:
        scene = LabScene(server.scene)
        wMo = getattr(sim.carrier, "wMo", None)
        scene.set_task(
            np.eye(4) if wMo is None else wMo, board, scenario.camera, scenario.desired_pose
        )
        plots = LabPlots(server.gui, len(scenario.target_points))
        out: dict[str, float] = {}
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
            lambda: draw_virtual_image(scenario.camera, last.pose, board, layers)
        )
        img = draw_virtual_image(scenario.camera, last.pose, board, layers)
        small = cv2.resize(img, FRUSTUM_IMAGE_SIZE, interpolation=cv2.INTER_AREA)
        gui_image = server.gui.add_image(img, format="jpeg", jpeg_quality=85)

        def scene_update() -> None:
            gui_image.image = img
            scene.update_camera(last.pose, scenario.camera, small)
            scene.update_trajectory(np.array([s.pose[:3, 3] for s in sim.steps]))
            if geoms is not None:
                scene.update_arm(geoms)

        out["scene_update_ms"] = _time(scene_update, 100)

        def plot_update() -> None:
            plots.shown = -1  # force a send
            plots.update(history)

        out["plot_update_ms"] = _time(plot_update, 100)
        out["frame_total_ms"] = sum(out.values())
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


def loop_rate(clients: int, robot: str | None, seconds: float) -> dict[str, float]:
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
        for s in sessions:
            s.wait_for(lambda x: x.status.word == "ready" and x.scenario.gain == 0.05, 30)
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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--robot", default="panda", help="arm (none: free-flying camera)")
    p.add_argument("--seconds", type=float, default=3.0, help="measuring window per client count")
    args = p.parse_args(argv)
    robot = None if args.robot == "none" else args.robot
    result = {
        "robot": robot,
        "frame_costs": frame_costs(robot),
        "loop": [loop_rate(n, robot, args.seconds) for n in (1, 5)],
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"one frame, server side ({robot or 'free-flying camera'}), median ms:")
    for k, v in result["frame_costs"].items():
        print(f"  {k:18s} {v:7.3f}")
    for r in result["loop"]:
        print(
            f"{r['clients']} client(s): {r['fps_mean']:.1f} frames/s per lab (min "
            f"{r['fps_min']:.1f}), frame work {r['frame_work_ms_median']:.2f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
