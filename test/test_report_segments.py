"""The report follows what was commanded: one segment per accepted command, each shape over
windows of its own period, no start-up or shutdown tail, the headline named by its segment."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from fwgp_ros.experiments import experiment, video
from fwgp_ros.experiments.report import main as report
from fwgp_ros.experiments.report import run_metrics
from fwgp_ros.experiments.run_data import RunData
from fwgp_ros.experiments.segments import segments
from fwgp_ros.share import experiments_dir

EIGHT = {"shape": "figure_eight", "period": 10.0, "blend_s": 1.0}
STAR = {"shape": "star", "period": 15.0, "blend_s": 1.0}
HOLD = {"shape": "hold", "point": [0.5, 0.0, 0.3], "blend_s": 1.0}


def test_each_command_is_a_segment_with_windows_of_its_own_period() -> None:
    parts = segments([(0.0, EIGHT), (30.0, STAR), (45.0, HOLD)], (0.5, 70.0), 5.0)
    assert [p.name for p in parts] == ["figure_eight (10 s)", "star (15 s)", "hold"]
    assert [(p.start, p.end) for p in parts] == [(0.5, 30.0), (30.0, 45.0), (45.0, 70.0)]
    # the eight's cycles count from its command; the one cut by the start of control is left out
    assert parts[0].windows() == [(10.0, 20.0), (20.0, 30.0)]
    assert parts[1].windows() == [(30.0, 45.0)]
    assert parts[2].windows() == [(45.0, 50.0), (50.0, 55.0), (55.0, 60.0), (60.0, 65.0),
                                  (65.0, 70.0)]


def test_a_status_the_recorder_got_late_describes_what_ran_from_the_start() -> None:
    parts = segments([(3.0, EIGHT)], (0.0, 40.0), 5.0)
    assert [(p.name, p.start, p.end) for p in parts] == [("figure_eight (10 s)", 0.0, 40.0)]
    assert segments([], (0.0, 12.0), 5.0)[0].windows() == [(0.0, 5.0), (5.0, 10.0)]


def synthetic_run() -> RunData:
    """An eight at 1 mm for 30 s, a star at 4 mm for 15 s, then 10 s of shutdown tangle at
    100 mm after the last joint command."""
    t = np.arange(0.0, 55.0, 0.01)
    desired = np.column_stack([t, np.zeros((t.size, 3))])
    error = np.where(t < 30.0, 1e-3, np.where(t < 45.0, 4e-3, 0.1))
    actual = desired.copy()
    actual[:, 1] += error
    return RunData("synthetic", desired, actual, np.empty((0, 2)),
                   commands=[(0.0, EIGHT), (30.0, STAR)], controlled=(0.0, 45.0))


def test_the_headline_is_the_last_segments_last_window_without_the_shutdown_tail() -> None:
    m = run_metrics(synthetic_run(), 5.0, None)
    assert m["final_segment"] == "star (15 s)"
    assert m["final_rmse_mm"] == pytest.approx(4.0)
    assert m["rmse_mm"] < 4.0  # the 100 mm tail is not in any figure
    assert max(w["end"] for w in m["windows"]) <= 45.0
    eight, star = m["segments"]
    assert [w["rmse_mm"] for w in eight["windows"]] == pytest.approx([1.0, 1.0, 1.0])
    assert len(star["windows"]) == 1


@pytest.fixture(scope="module")
def several(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bag of a headless run of two commands: an eight of 4 s for 8 s, then a hold."""
    folder = tmp_path_factory.mktemp("several")
    (folder / "worlds.yaml").write_text((experiments_dir() / "worlds.yaml").read_text())
    params = (experiments_dir().parent / "figure_eight.yaml").resolve()
    config = folder / "several.yaml"
    config.write_text(f"""
params: {params}
duration: 14.0
commands:
  - [0.0, "{{shape: figure_eight, period: 4.0}}"]
  - [8.0, "{{shape: hold}}"]
window: 2.0
methods: [analytic]
worlds: [ideal]
""")
    assert experiment.main([str(config), "--quiet", "-o", str(folder / "runs")]) == 0
    return folder / "runs" / "several" / "analytic_ideal"


def test_a_bag_of_several_commands_reports_each(several: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    assert report([str(several), "-o", str(out), "--window", "2"]) == 0
    m = json.loads((out / "report.json").read_text())["runs"]["analytic_ideal"]
    names = [(s["name"], len(s["windows"])) for s in m["segments"]]
    assert names == [("figure_eight (4 s)", 2), ("hold", 3)]  # hold: 8-14 s in 2 s windows
    assert m["final_segment"] == "hold"
    assert (out / "path_analytic_ideal.png").exists()  # one periodic shape: one path plot
    assert "figure_eight (4 s)" in (out / "report.md").read_text()


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB"), dtype=float))
    return out


@pytest.mark.parametrize("fmt", ["gif", "mp4"])
def test_the_video_shows_the_arm_moving(several: Path, tmp_path: Path, fmt: str) -> None:
    """Offscreen MuJoCo: every frame has a picture in it (not one flat colour) and the arm
    moves between frames, as it does in the bag."""
    assert report([str(several), "-o", str(tmp_path), "--video", fmt, "--video-speed", "4",
                   "--video-fps", "2"]) == 0
    path = tmp_path / f"video_analytic_ideal.{fmt}"
    if fmt == "gif":
        images = gif_frames(path)
    else:
        import imageio_ffmpeg

        reader = imageio_ffmpeg.read_frames(str(path))
        size = next(reader)["size"]
        images = [np.frombuffer(f, dtype=np.uint8).reshape(size[1], size[0], 3).astype(float)
                  for f in reader]
    assert len(images) == 7  # 14 s of run at 4x and 2 frames a second: t = 0, 2, 4, ... 12 s
    for image in images:
        assert image.std() > 20.0  # sky, floor and arm, not a blank frame
    moved = [np.abs(a - b).mean() for a, b in itertools.pairwise(images)]
    assert min(moved[:2]) > 0.5  # the eight moves the arm between frames


def test_a_video_without_an_opengl_context_is_one_line(several: Path, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    def no_context(width: int, height: int) -> None:
        raise video.VideoError("no offscreen OpenGL context (test)")

    monkeypatch.setattr(video, "_gl_context", no_context)
    assert report([str(several), "-o", str(tmp_path), "--video"]) == 1
    assert capsys.readouterr().err.strip() == "fwgp_report: no offscreen OpenGL context (test)"
