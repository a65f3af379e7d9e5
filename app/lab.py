"""`vs25-lab`: the live 2½-D visual-servoing lab in the browser (a viser server).

Each browser tab gets its own lab (`app.session.Session`): the 3-D scene (arm, camera
frustum with the live virtual image, goal frustum, board, trajectory), the virtual image,
the controls and the live plots, with the simulation in the tab's own thread.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time

import viser

from app.session import LabConfig, Session
from vs25.presets import PRESETS, load_scenario

log = logging.getLogger(__name__)


class LabServer:
    """A viser server that gives every connecting client its own Session."""

    def __init__(self, config: LabConfig, host: str = "127.0.0.1", port: int = 8080) -> None:
        load_scenario(config.scenario, {"robot": config.robot})  # fail early on bad options
        self.config = config
        self.server = viser.ViserServer(host=host, port=port, label="vs25 lab", verbose=False)
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        self.sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '::') else host}:{self.port}"

    def _connect(self, client: viser.ClientHandle) -> None:
        try:
            name = f"client{client.client_id}"
            session = Session(
                client.gui,
                client.scene,
                self.config,
                client.atomic,
                name=name,
                download=client.send_file_download,
            )
        except Exception:  # a tab that cannot be built must not take the server down
            log.exception("could not build the lab for client %s", client.client_id)
            client.gui.add_markdown("**error**: the lab could not start; see the server log.")
            return
        client.camera.position = session.scene.view_eye
        client.camera.look_at = session.scene.view_target
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def wait_for_sessions(self, count: int, timeout: float = 20.0) -> list[Session]:
        """The sessions once at least `count` clients are connected (for tests)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if len(self.sessions) >= count:
                    return list(self.sessions.values())
            time.sleep(0.02)
        raise TimeoutError(f"{count} lab sessions did not appear within {timeout:g} s")

    def stop(self) -> None:
        """Stop every session's thread and the server."""
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        self.server.stop()


def _parser() -> argparse.ArgumentParser:
    from robots import ARM_NAMES

    p = argparse.ArgumentParser(
        prog="vs25-lab",
        description="The 2½-D visual servoing lab (Malis, Chaumette & Boudet 1998) in the "
        "browser: every tab gets its own simulation, scene, controls and plots.",
    )
    p.add_argument("--port", type=int, default=8080, help="port to serve on (default 8080)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1, this machine only; 0.0.0.0 serves the network)",
    )
    p.add_argument(
        "--robot",
        choices=(*ARM_NAMES, "none"),
        default="panda",
        help="the arm a new tab starts with (default: panda; none: a free-flying camera)",
    )
    p.add_argument(
        "--scenario",
        default="paper",
        help=f"preset or .json/.toml file a new tab starts with ({', '.join(PRESETS)})",
    )
    p.add_argument(
        "--export-dir",
        default="vs25-export",
        help="where the Export button writes its directories (default ./vs25-export)",
    )
    p.add_argument(
        "--light-meshes",
        action="store_true",
        help="draw the arm with its collision meshes (fast in software WebGL)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Serve the lab until Ctrl-C."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("websockets").setLevel(logging.WARNING)
    robot = None if args.robot == "none" else args.robot
    config = LabConfig(
        scenario=args.scenario,
        robot=robot,
        light_meshes=args.light_meshes,
        export_dir=args.export_dir,
    )
    try:
        lab = LabServer(config, host=args.host, port=args.port)
    except (ValueError, OSError) as exc:
        print(f"vs25-lab: error: {exc}", file=sys.stderr)
        return 2
    print(f"vs25 lab: open {lab.url} in a browser (Ctrl-C stops it)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        lab.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
