"""`python -m app.screenshot docs/lab.png`: a screenshot of the lab mid-run, by the lab itself.

Starts the server in-process (collision meshes), opens it in headless Chromium, runs the
`paper` preset on the Panda until the camera is well under way, and saves the page.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.browser import CANVAS, chromium_available, launch
from app.lab import LabServer
from app.session import LabConfig


def take(out: Path, robot: str | None = "panda", images: int = 30, size=(1600, 1000)) -> Path:
    """Save a screenshot of the lab after `images` processed images of the paper run."""
    from playwright.sync_api import sync_playwright

    lab = LabServer(LabConfig(robot=robot, light_meshes=True), port=0)
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(lab.url)
            page.locator(CANVAS).wait_for(timeout=60_000)
            (session,) = lab.wait_for_sessions(1)
            session.wait_for(lambda s: s.frames > 0 and s.sim is not None, 30)
            session.controls.speed.value = 2.0
            session.command("run")
            session.wait_for(lambda s: len(s.history) >= images or s.sim.finished, 60)
            session.command("pause")
            session.wait_for(lambda s: not s.running, 5)
            close = page.locator(".mantine-Notification-closeButton")  # software-WebGL notice
            for i in range(close.count()):
                close.nth(i).click()
            page.wait_for_timeout(3000)  # let the software renderer draw the last frames
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        lab.stop()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.screenshot", description=__doc__)
    parser.add_argument("out", type=Path, nargs="?", default=Path("docs/lab.png"))
    parser.add_argument("--robot", default="panda", help="arm to show (none: free camera)")
    parser.add_argument("--images", type=int, default=30, help="images processed before")
    args = parser.parse_args(argv)
    if not chromium_available():
        print("app.screenshot: error: /usr/bin/chromium is not installed", file=sys.stderr)
        return 2
    robot = None if args.robot == "none" else args.robot
    print(take(args.out, robot, args.images))
    return 0


if __name__ == "__main__":
    sys.exit(main())
