"""Driving the lab in a headless Chromium (Playwright): for the screenshot and the tests.

Debian's chromium with software WebGL (SwiftShader); never `playwright install`.
"""

from __future__ import annotations

import os
from pathlib import Path

CHROMIUM = os.environ.get("VS25_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
CANVAS = "canvas[data-engine^='three.js']"  # the 3-D view (the page's first canvas is empty)


def chromium_available() -> bool:
    """Whether the Chromium binary the browser tooling drives is installed."""
    return Path(CHROMIUM).is_file()


def launch(playwright, headless: bool = True):
    """A Chromium browser from a `sync_playwright()` context."""
    return playwright.chromium.launch(
        executable_path=CHROMIUM, headless=headless, args=list(CHROMIUM_ARGS)
    )


def slider(page, handle):
    """The Playwright locator of a viser slider handle's thumb."""
    return page.locator(f"[id='{handle._impl.uuid}'] [role=slider]")
