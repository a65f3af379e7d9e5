"""The lab's tools, server-side (no browser): the convergence map (computes in a child
process, reports progress, cancels, loads a start into the lab), side by side (three
single runs, the table, the ghosts) and export (files, figures, the download)."""

from __future__ import annotations

import io
import zipfile

import cv2
import numpy as np
import pytest
import viser

from app.compare import comparison_markdown, run_laws_from
from app.map_job import MapJob, MapOptions, batch_scenario, make_job
from app.session import LabConfig, Session
from vs25.presets import load_scenario
from vs25.simulation import run


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture()
def downloads():
    return []


@pytest.fixture()
def lab(server, tmp_path, downloads):
    config = LabConfig(light_meshes=True, export_dir=str(tmp_path / "export"))
    session = Session(
        server.gui,
        server.scene,
        config,
        server.atomic,
        download=lambda name, content: downloads.append((name, content)),
    )
    assert session.wait_for(lambda s: s.frames > 0 and s.status.word == "ready")
    yield session
    session.close()


def _wait_job(session: Session, phases: tuple[str, ...], timeout: float = 60.0, after=None) -> list:
    """Every state the map job (another one than `after`) went through until one of phases
    (polled every 20 ms)."""
    seen = []

    def reached(s: Session) -> bool:
        job = s.map_tab.job
        if job is None or job is after:
            return False
        state = job.state()
        if not seen or seen[-1] != state:
            seen.append(state)
        return state.phase in phases

    assert session.wait_for(reached, timeout), seen[-1:]
    return seen


def test_map_computes_with_progress_and_a_start_loads_into_the_lab(lab):
    h = lab.map_tab.handles
    h.count.value = 50
    lab.map_tab.request("compute")
    seen = _wait_job(lab, ("done", "error", "cancelled"))
    assert seen[-1].phase == "done", seen[-1].text
    assert lab.wait_for(lambda s: s.map_tab.result is seen[-1].result)
    assert any(s.phase == "computing" and 0.0 < s.fraction < 1.0 for s in seen)
    result = lab.map_tab.result
    assert (
        result is not None
        and result.size == 50
        and list(result.results) == ["2.5d", "ibvs", "pbvs"]
    )
    assert lab.wait_for(lambda s: s.map_tab.handles.image.visible)
    img = h.image.image
    assert img.shape[0] > 3 * 360 and (img < 250).any()  # the three panels, stacked
    assert "2.5d**:" in h.summary.content and "% converged" in h.summary.content
    # the same outcome as the batch in this process
    assert result.results["2.5d"].convergence_rate > result.results["ibvs"].convergence_rate

    failure = result.next_failure(0, "ibvs")
    assert failure is not None and result.results["ibvs"].status[failure] != "converged"
    h.cell.value = failure
    lab.map_tab.request("load")
    want = result.initial_poses[failure]
    assert lab.wait_for(
        lambda s: s.status.word == "ready" and np.allclose(s.scenario.initial_pose, want, atol=1e-9)
    ), lab.status
    assert f"**start {failure}**" in h.cell_info.content
    single = run(lab.scenario.with_changes(law="ibvs"))  # Run replays the map's start
    assert single.status == result.results["ibvs"].status[failure]
    assert "loaded" in h.status.content


def test_map_cancel_and_errors_are_statuses(lab):
    h = lab.map_tab.handles
    h.count.value = 10_000
    lab.map_tab.request("compute")
    _wait_job(lab, ("computing",))
    frames = lab.frames
    lab.command("step")  # the live lab carries on meanwhile
    assert lab.wait_for(lambda s: s.status.iteration == 1 and s.frames > frames)
    lab.map_tab.request("cancel")
    seen = _wait_job(lab, ("cancelled", "done", "error"), 20)
    assert seen[-1].phase == "cancelled", seen[-1].text
    assert lab.wait_for(lambda s: "cancelled" in s.map_tab.handles.status.content)

    h.mode.value = "grid"
    h.rotation.value = "0:90"  # no COUNT
    lab.map_tab.request("compute")
    seen = _wait_job(lab, ("cancelled", "done", "error"), after=lab.map_tab.job)
    assert seen[-1].phase == "error" and "START:STOP:COUNT" in seen[-1].text
    assert lab.wait_for(lambda s: "error" in s.map_tab.handles.status.content)
    h.rotation.value = "0:90:2"
    h.distance.value = "0.2:0.3:3"
    lab.map_tab.request("compute")
    seen = _wait_job(lab, ("cancelled", "done", "error"), after=lab.map_tab.job)
    assert seen[-1].phase == "done"
    assert lab.wait_for(lambda s: s.map_tab.result is seen[-1].result)
    assert lab.map_tab.result.size == 6
    assert lab.map_tab.result.results["2.5d"].status[0] == "converged"  # the goal's own turn
    assert lab.status.word not in ("error", "invalid")


def test_map_job_parts():
    arm = load_scenario("paper", {"robot": "panda", "measurement": "image"})
    mapped, notes = batch_scenario(arm)
    assert mapped.robot is None and mapped.measurement == "ideal" and len(notes) == 2
    with pytest.raises(ValueError, match="between 1 and 10000"):
        make_job(mapped, MapOptions(count=0))
    job = MapJob(make_job(mapped, MapOptions(count=20, laws=("2.5d",))))
    assert job.join(60)
    state = job.state()
    assert state.phase == "done" and list(state.result.results) == ["2.5d"]
    assert state.result.next_failure(0, "pbvs") is None  # not in the map


def test_side_by_side_matches_single_runs_and_clears_on_reset(lab):
    lab.compare.request()
    assert lab.wait_for(lambda s: s.compare.runs is not None, 30), lab.compare.status.content
    runs = lab.compare.runs
    assert [r.law for r in runs] == ["2.5d", "ibvs", "pbvs"]
    for r in runs:
        single = run(lab.scenario.with_changes(law=r.law))
        assert r.status == single.status and r.result.iterations == single.iterations
    table = lab.compare.table.content.replace("\u200b", "")
    assert len(table.splitlines()) == 2 + 3
    assert "2½-D | <span style='color:green'>**converged**</span> | 66 | 0.45 |" in table
    assert "features_left_image" in table and "path (cm)" in table
    assert len(lab.compare.ghosts.nodes) >= 6  # a path, a frustum and a label per law
    assert lab.compare.image.visible
    lab.command("reset")
    assert lab.wait_for(lambda s: s.compare.runs is None and not s.compare.ghosts.nodes)
    assert lab.compare.table.content == ""


def test_side_by_side_reports_a_run_that_cannot_start():
    scenario = load_scenario("near-goal")
    runs = run_laws_from(scenario.with_changes(max_iterations=3), ("2.5d",))
    assert runs[0].status == "max_iterations"
    assert "max_iterations" in comparison_markdown(runs).replace("\u200b", "")


def test_export_writes_the_run_and_offers_a_zip(lab, tmp_path, downloads):
    lab.export.request()
    assert lab.wait_for(lambda s: "nothing to export" in s.export.status.content)
    for k in (1, 2, 3):
        lab.command("step")
        assert lab.wait_for(lambda s, k=k: s.status.iteration == k)
    lab.export.request()
    assert lab.wait_for(lambda s: s.export.last is not None, 30)
    out = lab.export.last
    assert not out.error and out.directory.parent == tmp_path / "export"
    assert out.directory.name.startswith("paper-2.5d-")
    names = sorted(p.name for p in out.files)
    assert "run.json" in names and "run.csv" in names and len(names) == 8
    for p in out.files:
        assert p.is_file() and p.stat().st_size > 0
        if p.suffix == ".png":
            img = cv2.imread(str(p))
            assert img is not None and (img < 250).any()
    assert len((out.directory / "run.csv").read_text().splitlines()) == 1 + 3
    assert str(out.directory.resolve()) in lab.export.status.content
    ((name, content),) = downloads
    assert name == f"{out.directory.name}.zip"
    assert sorted(zipfile.ZipFile(io.BytesIO(content)).namelist()) == names
