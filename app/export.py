"""Export from the lab: the live run's JSON and CSV and the paper-style figures (app/figures.py,
the same files as `vs25 run --figures`), written on the server under the lab's export
directory (`<dir>/<scenario>-<law>-<timestamp>/`) and offered to the browser tab as one zip.

The directory is the server's (`vs25-lab --export-dir`), not a GUI field: a classroom
server should not let a tab write anywhere. Writing the figures takes a few hundred ms,
so it runs in a background thread; the callback only raises a flag.
"""

from __future__ import annotations

import io
import logging
import re
import threading
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import viser

from app.figures import write_figures, write_run_files
from app.lab_hooks import LabHooks
from vs25.simulation import RunResult

log = logging.getLogger(__name__)


def export_directory(root: str | Path, scenario_name: str, law: str, now: float) -> Path:
    """root/<scenario>-<law>-<YYYYmmdd-HHMMSS> (the name made safe for a file name)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{scenario_name}-{law}").strip("._") or "run"
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now))
    return Path(root) / f"{safe}-{stamp}"


def export_run(result: RunResult, directory: Path) -> list[Path]:
    """run.json, run.csv and the figures of result in directory (made if missing)."""
    data = result.to_json_dict()
    return [*write_run_files(data, directory), *write_figures(data, directory)]


def zip_files(paths: list[Path]) -> bytes:
    """The files as one zip archive (flat, their own names)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in paths:
            archive.write(path, path.name)
    return buffer.getvalue()


@dataclass(frozen=True)
class ExportOutcome:
    """A finished export: the directory and its files, or the error."""

    directory: Path | None
    files: tuple[Path, ...] = ()
    error: str = ""
    downloaded: bool = False


class ExportPanel:
    """The Export folder of one lab: a button and what the last export did."""

    def __init__(self, gui: viser.GuiApi, root: str | Path) -> None:
        self.root = Path(root)
        with gui.add_folder("Export", expand_by_default=False):
            self.button = gui.add_button(
                "Export run",
                icon=viser.Icon.DOWNLOAD,
                hint="the run so far: JSON, CSV and Figs. 12–17 as PNG, on the server and "
                "as a zip download",
            )
            self.status = gui.add_markdown(f"*writes under `{self.root}/`*")
        self.last: ExportOutcome | None = None
        self._requested = threading.Event()
        self._lock = threading.Lock()
        self._pending: ExportOutcome | None = None
        self._busy = False
        self.button.on_click(lambda _event: self._requested.set())

    def request(self) -> None:
        """As the button: export the live run."""
        self._requested.set()

    @property
    def busy(self) -> bool:
        return self._busy

    # -- the session's thread -----------------------------------------------------------
    def tick(self, lab: LabHooks) -> None:
        if self._requested.is_set():
            self._requested.clear()
            self._start(lab)
        with self._lock:
            outcome, self._pending = self._pending, None
        if outcome is not None:
            self._busy = False
            self.status.content = _describe(outcome)
            self.last = outcome

    def _start(self, lab: LabHooks) -> None:
        if self._busy:
            return
        snapshot = lab.run_snapshot()
        if snapshot is None or not snapshot.steps:
            self.status.content = "*nothing to export yet: Step or Run first*"
            return
        self._busy = True
        self.status.content = "*exporting…*"
        directory = export_directory(
            self.root, snapshot.scenario.name, snapshot.scenario.law, time.time()
        )
        threading.Thread(
            target=self._work, args=(snapshot, directory, lab), name="vs25-export", daemon=True
        ).start()

    def _work(self, snapshot: RunResult, directory: Path, lab: LabHooks) -> None:
        try:
            files = export_run(snapshot, directory)
            sent = lab.download(f"{directory.name}.zip", zip_files(files))
            outcome = ExportOutcome(directory, tuple(files), downloaded=sent)
        except (OSError, ValueError) as exc:
            outcome = ExportOutcome(directory, error=f"{type(exc).__name__}: {exc}")
        except Exception as exc:  # anything unforeseen is the panel's status, never a crash
            log.exception("export failed")
            outcome = ExportOutcome(directory, error=f"{type(exc).__name__}: {exc}")
        with self._lock:
            self._pending = outcome


def _describe(outcome: ExportOutcome) -> str:
    if outcome.error:
        return f"<span style='color:red'>**export failed**</span>: {outcome.error}"
    where = outcome.directory.resolve() if outcome.directory is not None else "?"
    text = f"**exported** {len(outcome.files)} files to `{where}`"
    if outcome.downloaded:
        text += "  \nthe zip is offered for download (see the notification)"
    return text
