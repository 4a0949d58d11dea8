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


def test_before_the_first_command_the_span_is_a_segment_of_its_own() -> None:
    parts = segments([(5.0, EIGHT)], (0.0, 40.0), 5.0)
    assert [(p.name, p.start, p.end) for p in parts] == [("no command", 0.0, 5.0),
                                                        ("figure_eight (10 s)", 5.0, 40.0)]
    assert parts[1].windows() == [(5.0, 15.0), (15.0, 25.0), (25.0, 35.0)]  # its own cycles
    assert segments([], (0.0, 12.0), 5.0)[0].windows() == [(0.0, 5.0), (5.0, 10.0)]


def test_a_hold_shorter_than_its_window_has_no_window_and_no_nan() -> None:
    t = np.arange(0.0, 21.0, 0.01)
    run = RunData("short hold", np.column_stack([t, np.zeros((t.size, 3))]),
                  np.column_stack([t, np.full((t.size, 3), 1e-3)]), np.empty((0, 2)),
                  commands=[(0.0, EIGHT), (20.0, HOLD),
                            (20.0, {"shape": "point", "blend_s": 1.0})],
                  controlled=(0.0, 20.5))
    m = run_metrics(run, 5.0, None)
    assert [p["name"] for p in m["segments"]] == ["figure_eight (10 s)", "point"]
    assert m["segments"][1]["windows"] == [] and m["segments"][1]["rmse_mm"] is None  # blend
    assert m["final_segment"] == "figure_eight (10 s)"
    json.dumps(m, allow_nan=False)  # the report's JSON has no NaN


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
    assert m["controlled_s"] == [0.0, 45.0]
    eight, star = m["segments"]
    assert star["end"] == 45.0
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
    written = (out / "report.json").read_bytes()
    assert report([str(several), "-o", str(out), "--window", "3"]) == 2  # not overwritten
    assert (out / "report.json").read_bytes() == written
    assert report([str(several), "-o", str(out), "--window", "2", "--force"]) == 0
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
    r, g, b = (images[3][..., i] for i in range(3))
    assert ((r > 150) & (g < 80) & (b < 80)).sum() > 50  # the tracked point's red trail
    moved = [np.abs(a - b).mean() for a, b in itertools.pairwise(images)]
    assert min(moved[:2]) > 0.5  # the eight moves the arm between frames


def test_a_video_without_an_opengl_context_is_one_line_after_the_report(
        several: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    def no_context(width: int, height: int) -> None:
        raise video.VideoError("no offscreen OpenGL context (test)")

    monkeypatch.setattr(video, "_gl_context", no_context)
    assert report([str(several), "-o", str(tmp_path), "--video"]) == 1
    assert capsys.readouterr().err.strip() == "fwgp_report: no offscreen OpenGL context (test)"
    assert (tmp_path / "report.md").exists()  # the report does not depend on rendering


def test_a_gif_too_long_to_hold_is_refused_before_rendering(several: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]
                                                            ) -> None:
    assert report([str(several), "-o", str(tmp_path), "--video", "gif",
                   "--video-fps", "120", "--video-speed", "0.5"]) == 1  # 3360 frames
    assert "raise --video-speed" in capsys.readouterr().err


def write_pipeline_bag(folder: Path, statuses: list[tuple[float, dict]]) -> Path:
    """A bag as a realtime pipeline records it: 20 s of points and joint commands from 0 s,
    torques only from 2 s (the controller came up late), and the given trajectory/status
    messages at their log times."""
    from std_msgs.msg import Float64MultiArray, String

    from fwgp_ros.bag.writer import BagWriter
    from fwgp_ros.kinematics.wam_dh import JOINT_NAMES, THETA_REST
    from fwgp_ros.ros.cdr import serialize
    from fwgp_ros.ros.messages import joint_state, point_stamped, to_stamp

    bag = BagWriter(folder)
    ch = {name: bag.add_topic(name, kind, []) for name, kind in (
        ("/task_space/desired", "geometry_msgs/msg/PointStamped"),
        ("/task_space/end_effector", "geometry_msgs/msg/PointStamped"),
        ("/joint_command", "sensor_msgs/msg/JointState"),
        ("/effort_controller/commands", "std_msgs/msg/Float64MultiArray"),
        ("/trajectory/status", "std_msgs/msg/String"))}
    timed = sorted([(at, "status", status) for at, status in statuses]
                   + [(k * 0.01, "stream", None) for k in range(2001)], key=lambda x: x[0])
    for at, kind, status in timed:
        ns = round(at * 1e9)
        if kind == "status":
            bag.write(ch["/trajectory/status"], serialize(String(data=json.dumps(status))), ns, ns)
            continue
        for topic in ("/task_space/desired", "/task_space/end_effector"):
            bag.write(ch[topic], serialize(point_stamped(to_stamp(at), "wam_base",
                                                         np.array([0.5, 0.0, 0.3]))), ns, ns)
        bag.write(ch["/joint_command"], serialize(joint_state(to_stamp(at), JOINT_NAMES,
                                                              THETA_REST)), ns, ns)
        if at >= 2.0:
            bag.write(ch["/effort_controller/commands"],
                      serialize(Float64MultiArray(data=[0.0] * 7)), ns, ns)
    bag.close()
    return folder


def test_a_pipeline_bag_is_cut_where_torques_flow_and_at_each_command_that_took_over(
        tmp_path: Path) -> None:
    from fwgp_ros.bag.reader import BagReader
    from fwgp_ros.experiments.run_data import load_run

    statuses = [(0.0, {"state": "active", "active": HOLD}),
                (0.0, {"state": "accepted", "active": EIGHT}),
                (8.0, {"state": "rejected", "active": EIGHT, "reason": "test"}),
                (12.0, {"state": "accepted", "active": STAR})]
    run = load_run(BagReader(write_pipeline_bag(tmp_path / "live", statuses)), "live")
    assert run.controlled == (2.0, 20.0)
    parts = run_metrics(run, 5.0, None)["segments"]
    assert [(p["name"], p["start"], p["end"]) for p in parts] == [
        ("figure_eight (10 s)", 2.0, 12.0), ("star (15 s)", 12.0, 20.0)]
    # a recorder that subscribed at 5 s got only the latched status: it ran from the start
    late = load_run(BagReader(write_pipeline_bag(tmp_path / "late", [(5.0, statuses[1][1])])),
                    "late")
    assert [(p["name"], p["start"]) for p in run_metrics(late, 5.0, None)["segments"]] == [
        ("figure_eight (10 s)", 2.0)]
