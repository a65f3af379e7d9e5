"""What the lab's tools (convergence map, side by side, export) may ask of their lab.

The Session implements it; each tool's `tick(lab)` runs in the session's thread, outside
its simulation lock, and its GUI callbacks only raise flags or queue requests.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from app.image_pane import Board
from vs25.scenario import Scenario
from vs25.simulation import RunResult


class LabHooks(Protocol):
    """The lab as its tools see it."""

    def current_scenario(self) -> Scenario | None:
        """The scenario the controls describe (None while they are invalid)."""
        ...

    def load_initial_pose(self, oMc0: np.ndarray) -> None:
        """Put oMc0 (4, 4) into the initial-pose controls (applied at the next frame)."""
        ...

    def run_snapshot(self) -> RunResult | None:
        """The live run so far (its steps copied), None before a run exists."""
        ...

    def world_from_target(self) -> np.ndarray:
        """wMo (4, 4): where the scene draws the board's frame O."""
        ...

    def task_board(self) -> Board:
        """The board the scene and the image pane draw."""
        ...

    def download(self, filename: str, content: bytes) -> bool:
        """Offer a file to this lab's browser tab; False when the lab has no client."""
        ...
