"""``terrasim report``: one self-contained HTML page of a run or sweep folder, its rut video in H.264 that headless
Chromium plays to the run's length, a page without a video element where no encoder is installed, and bad folders
refused with exit 2 naming the missing file or the version."""

from __future__ import annotations

import base64
import io as bytes_io
import json
import shutil
import sys
from html.parser import HTMLParser
from pathlib import Path

import av
import cv2
import numpy as np
import pandas as pd
import pytest

from terrasim.cli import main
from terrasim.errors import InputError
from terrasim.report import write_report
from terrasim.scene.scene_schema import RenderSpec
from terrasim.simulation.outputs import read_run
from terrasim.sweep.run import run_sweep

SHORT = ["--set", "terrain.cell_size=0.0075", "--set", "run.distance=0.3", "--set", "run.frame_every=2", "--quiet"]
SWEEP = ["terrain.cell_size=0.015", "sweep.axes.layout=['4WD']"]
CHROMIUM = Path("/usr/bin/chromium")
# as root and offline: no sandbox, no GPU, nothing fetched; Playwright gives each launch a fresh --user-data-dir
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


class Elements(HTMLParser):
    """Every start tag with its attributes, to check what a page refers to."""

    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def of(self, tag):
        return [attrs for name, attrs in self.tags if name == tag]


def elements(page: str) -> Elements:
    parser = Elements()
    parser.feed(page)
    return parser


def decoded(uri: str, mime: str) -> bytes:
    prefix = f"data:{mime};base64,"
    assert uri.startswith(prefix)
    return base64.b64decode(uri[len(prefix):])


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A short run, its report written by ``terrasim run --report``."""
    folder = tmp_path_factory.mktemp("report") / "run"
    assert main(["run", "muro1997-4wd", "--out", str(folder), *SHORT, "--report"]) == 0
    return folder


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """One sweep with the derived T_Dmax table that the plots need (three slips), one without it."""
    folder = tmp_path_factory.mktemp("sweeps")
    run_sweep("sweep-coarse", folder / "tdmax", show_progress=False,
              overrides=SWEEP + ['sweep.derived=["tdmax"]', "sweep.axes.slip=[0.1, 0.2, 0.3]"])
    run_sweep("sweep-coarse", folder / "plain", show_progress=False, overrides=SWEEP)
    return folder


def video_length(folder) -> tuple[int, int]:
    """(frames saved, frames a second of the video) of a run."""
    run = read_run(folder)
    return len(run["frames"]["time_s"]), RenderSpec(**run["summary"]["scene"]["content"].get("render", {})).fps


def test_run_report_is_one_page_with_everything_inside(run_folder, capsys):
    page = (run_folder / "report.html").read_text()
    summary = json.loads((run_folder / "summary.json").read_text())
    tags = elements(page)
    # nothing outside the file: no script, style sheet or link; every source a data: URI
    assert not tags.of("script") and not tags.of("link")
    sources = [attrs.get("src", "") for _, attrs in tags.tags if "src" in attrs]
    assert sources and all(s.startswith("data:") for s in sources)
    assert "http://" not in page and "https://" not in page
    # the scene, its TOML (with the --set values) and the summary's values with units
    assert "muro1997-4wd" in page and summary["scene"]["content"]["scene"]["description"] in page
    assert "<summary>the scene as run (muro1997-4wd.toml" in page and "distance = 0.3" in page
    assert "status: complete" in page
    effort = summary["results"]["steady_effective_effort_N"]
    assert f"<td>steady effective effort (N)</td><td class=\"number\">{effort:.4g}</td>" in page
    # four pictures (time series, rut, profiles, 3-D view), each a PNG that decodes
    pictures = [cv2.imdecode(np.frombuffer(decoded(a["src"], "image/png"), np.uint8), cv2.IMREAD_COLOR)
                for a in tags.of("img")]
    assert len(pictures) == 4 and all(p is not None and p.shape[0] > 100 for p in pictures)
    # one video: H.264 in MP4, with every frame of the run
    (video,) = tags.of("video")
    assert "controls" in video
    with av.open(bytes_io.BytesIO(decoded(video["src"], "video/mp4"))) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert sum(1 for _ in container.decode(stream)) == video_length(run_folder)[0]


def test_render_writes_h264_with_every_frame_at_the_scene_rate(run_folder, tmp_path, capsys):
    """Browsers play H.264 (4:2:0) in MP4; OpenCV's MPEG-4 Part 2 ('mp4v') they do not."""
    assert main(["render", str(run_folder), "--what", "video", "--out", str(tmp_path)]) == 0
    frames, fps = video_length(run_folder)
    with av.open(str(tmp_path / "rut_depth.mp4")) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.format.name) == ("h264", "yuv420p")
        assert sum(1 for _ in container.decode(stream)) == frames
        assert container.duration / 1e6 == pytest.approx(frames / fps, abs=1 / fps)


@pytest.mark.skipif(not CHROMIUM.is_file(), reason="headless Chromium is not installed (/usr/bin/chromium: "
                    "apt-get install chromium)")
def test_chromium_plays_the_report_video_to_the_run_length(run_folder, tmp_path):
    from playwright.sync_api import sync_playwright

    frames, fps = video_length(run_folder)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto((run_folder / "report.html").as_uri())
            # playable (enough data to play on) or refused (MPEG-4 Part 2, say: MEDIA_ERR_SRC_NOT_SUPPORTED)
            page.wait_for_function("(v => v.readyState >= 3 || v.error)(document.querySelector('video'))",
                                   timeout=30_000)
            state = page.evaluate("(() => { const v = document.querySelector('video'); return {ready: v.readyState, "
                                  "duration: v.duration, error: v.error && v.error.code}; })()")
            assert state["error"] is None and state["ready"] >= 3
            assert state["duration"] == pytest.approx(frames / fps, abs=1 / fps)
            # every picture decoded in the browser too
            assert page.evaluate("[...document.images].every(i => i.complete && i.naturalWidth > 0)")
            page.evaluate("document.querySelector('video').play()")
            page.wait_for_function(f"document.querySelector('video').currentTime > {0.4 * frames / fps}",
                                   timeout=30_000)
            # paused on a frame the compositor has presented (a loaded machine can otherwise shoot a blank box)
            page.evaluate("new Promise(done => { const v = document.querySelector('video'); v.pause(); "
                          "v.requestVideoFrameCallback(() => done()); v.currentTime = v.currentTime; })")
            page.locator("video").screenshot(path=str(tmp_path / "video_playing.png"))
            page.evaluate("document.querySelector('video').play()")
            # played to its end, through every frame (the page then shows the last one: the final rut)
            page.wait_for_function("document.querySelector('video').ended", timeout=30_000)
            assert page.evaluate("document.querySelector('video').currentTime") == pytest.approx(frames / fps,
                                                                                                  abs=1 / fps)
            page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        finally:
            browser.close()
    for name in ("report.png", "video_playing.png"):
        shot = cv2.imread(str(tmp_path / name))
        assert shot is not None and shot.std() > 10, name  # a picture, not a blank page


def test_without_an_encoder_the_page_shows_the_frames_and_a_notice(run_folder, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "av", None)  # import av fails: PyAV is not installed
    page = write_report(run_folder, tmp_path / "no_video.html").read_text()
    tags = elements(page)
    frames = video_length(run_folder)[0]
    assert not tags.of("video")
    assert page.count('class="notice">No video: no H.264 encoder: PyAV is not installed') == 1
    assert len(tags.of("img")) == 4 + min(frames, 48)
    # terrasim render cannot write the video: a one-line failure that says why, and no file
    assert main(["render", str(run_folder), "--what", "video", "--out", str(tmp_path / "render")]) == 1
    assert "failed: no H.264 encoder: PyAV is not installed" in capsys.readouterr().err
    assert not list((tmp_path / "render").glob("*.mp4"))


def test_sweep_report_has_the_table_with_units_and_the_plots(sweeps, tmp_path, capsys):
    out = tmp_path / "sweep.html"
    assert main(["report", str(sweeps / "tdmax"), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"report: {out}"
    page = out.read_text()
    results = pd.read_parquet(sweeps / "tdmax" / "results.parquet")
    for header in ("effort (N)", "sinkage_front (m)", "slope (rad)", "eccentricity (-)", "slip (-)"):
        assert f"<th>{header}</th>" in page
    table = page.split("<h2>Results: one row per scenario and model</h2>")[1].split("</section>")[0]
    assert table.count("<td>grid</td>") == results[results["model"] == "grid"]["scenario"].nunique() == 45
    assert "<h2>Derived: tdmax</h2>" in page
    (plot,) = elements(page).of("img")  # tdmax_4WD.png: one layout
    assert cv2.imdecode(np.frombuffer(decoded(plot["src"], "image/png"), np.uint8), cv2.IMREAD_COLOR) is not None
    assert not list((sweeps / "tdmax").glob("*.png"))  # drawn in a scratch copy: the sweep folder is as it was


def test_sweep_report_without_plots_shows_the_table_and_a_notice(sweeps, tmp_path, capsys, monkeypatch):
    """A sweep whose plots cannot be drawn still gets its page: the table, and one line saying why."""
    import terrasim.sweep.plot

    def refuse(folder):
        raise InputError("--plot", str(folder), "a finished sweep")

    monkeypatch.setattr(terrasim.sweep.plot, "plot_sweep", refuse)
    assert main(["report", str(sweeps / "plain"), "--out", str(tmp_path / "plain.html")]) == 0
    page = (tmp_path / "plain.html").read_text()
    assert "<th>effort (N)</th>" in page and not elements(page).of("img")
    assert page.count('class="notice">No plots for this sweep: they need a finished sweep.') == 1


def test_an_interrupted_run_is_reported_as_such(run_folder, tmp_path, capsys):
    """Its files are whole (a stopped run writes them all, ``complete: false``): the page says what it shows."""
    folder = tmp_path / "interrupted"
    shutil.copytree(run_folder, folder)
    _damage(folder, "summary.json", {"complete": False, "status": "interrupted", "reason": "SIGTERM"})
    assert main(["report", str(folder), "--out", str(tmp_path / "page.html")]) == 0
    page = (tmp_path / "page.html").read_text()
    assert ('<p class="status-bad">status: interrupted (SIGTERM); the run was interrupted: what it wrote up to then '
            "is shown</p>") in page


def _damage(folder: Path, file: str, change) -> None:
    path = folder / file
    if change is None:
        path.unlink()
    else:
        data = json.loads(path.read_text())
        data.update(change)
        path.write_text(json.dumps(data))


@pytest.mark.parametrize("kind, file, change, message", [
    ("run", "frames.npz", None, "accepted a complete run; missing: frames.npz"),
    ("run", "summary.json", None, "accepted a complete run; missing: summary.json"),
    ("run", "summary.json", {"format_version": 0}, "accepted format version 1 (this folder is version 0)"),
    ("sweep", "manifest.json", {"format_version": 0}, "accepted format version 1 (this folder is version 0)"),
    ("sweep", "manifest.json", {"complete": False}, "manifest.json says it is not complete"),
    ("sweep", "results.parquet", None, "missing: results.parquet"),
])
def test_an_incomplete_or_older_folder_exits_2_naming_what(run_folder, sweeps, tmp_path, capsys, kind, file, change,
                                                            message):
    folder = tmp_path / kind
    shutil.copytree(run_folder if kind == "run" else sweeps / "plain", folder)
    (folder / "report.html").unlink(missing_ok=True)
    _damage(folder, file, change)
    assert main(["report", str(folder)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("terrasim report: invalid input: ") and message in error
    assert not (folder / "report.html").exists()


def test_a_missing_folder_or_a_bad_out_exits_2_before_any_work(run_folder, tmp_path, capsys):
    assert main(["report", str(tmp_path / "absent")]) == 2
    assert "this folder does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "terrasim run (summary.json, ...) or terrasim sweep (manifest.json)" in capsys.readouterr().err
    assert main(["report", str(run_folder), "--out", str(tmp_path / "page.txt")]) == 2
    assert "--out = " in capsys.readouterr().err and not (tmp_path / "page.txt").exists()
    assert main(["report", str(run_folder), "--out", str(tmp_path)]) == 2
    assert "this path is a folder" in capsys.readouterr().err
