"""``fwgp_report --video``: the arm of a bag, rendered offscreen by MuJoCo, to MP4 or GIF.

Each frame poses the simulator's own WAM model at the bag's ``joint_states`` (matched by joint
name) and draws in what the bag says around it: the desired path (one period back and ahead,
black), the desired point (green), the tracked point's last two seconds (red) and, when the
bag has ``task_space/ball``, the ball and its string as measured. Rendering needs an OpenGL
context without a display: EGL (Mesa's software rasteriser is enough, ~6 ms a frame at
640×480), else OSMesa. MP4 is written by the ffmpeg that ``imageio-ffmpeg`` ships, GIF by
Pillow.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fwgp_ros.bag.errors import BagError
from fwgp_ros.bag.reader import BagReader
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES
from fwgp_ros.ros.message_types import decode
from fwgp_ros.ros.messages import from_stamp

WIDTH, HEIGHT = 640, 480
TRAIL_S = 2.0  # s of the tracked point drawn behind it
DEFAULT_PATH_S = 10.0  # s of desired path drawn either side of now, with no command known
FLOOR_Z = -0.346  # m in wam_base: the bottom of the base's geometry
GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"  # Debian/Ubuntu: what EGL rendering needs


class VideoError(Exception):
    """The video cannot be made (no OpenGL context, no joint states, bad options)."""


@dataclass
class Streams:
    """What a video draws, on the run's axis (s since the first desired point)."""

    joints: np.ndarray  # (N, 8): t, θ1..θ7, at most one per frame
    desired: np.ndarray  # (M, 4): t, x, y, z
    tracked: np.ndarray  # (K, 4)
    ball: np.ndarray  # (L, 4), empty without a ball
    flange: np.ndarray  # (L', 4)


def read_streams(reader: BagReader, tracked: str, fps: float, speed: float,
                 namespace: str = "") -> Streams:
    """The bag's joint states (one per frame's worth of run time) and points."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    names = {"joints": f"{ns}/joint_states", "desired": f"{ns}/task_space/desired",
             "tracked": f"{ns}/task_space/{tracked}", "ball": f"{ns}/task_space/ball",
             "flange": f"{ns}/task_space/end_effector"}
    for key in ("joints", "desired"):
        if names[key] not in reader.topics:
            raise BagError(f"{reader.folder}: no {names[key]} in the bag, so no video")
    kind = {v: k for k, v in names.items() if v in reader.topics}
    step = speed / fps  # s of run time between frames
    rows: dict[str, list[Any]] = {k: [] for k in names}
    next_joint = -math.inf
    for m in reader.messages(list(kind)):
        key = kind[m.topic]
        if key == "joints":
            if 1e-9 * m.log_time < next_joint:  # decode only what a frame shows
                continue
            next_joint = 1e-9 * m.log_time + 0.9 * step
            msg = decode(m.type, m.data)
            index = {n: i for i, n in enumerate(msg.name)}
            if not all(n in index for n in JOINT_NAMES) or len(msg.position) != len(msg.name):
                continue
            q = [msg.position[index[n]] for n in JOINT_NAMES]
            if np.isfinite(q).all():
                rows["joints"].append((from_stamp(msg.header.stamp), *q))
        else:
            msg = decode(m.type, m.data)
            rows[key].append((from_stamp(msg.header.stamp), msg.point.x, msg.point.y,
                              msg.point.z))
    arrays = {k: np.array(v, dtype=float).reshape(-1, 8 if k == "joints" else 4)
              for k, v in rows.items()}
    if len(arrays["joints"]) == 0 or len(arrays["desired"]) == 0:
        raise BagError(f"{reader.folder}: no usable joint states or desired points for a video")
    t0 = arrays["desired"][0, 0]
    for a in arrays.values():
        a[:, 0] -= t0
    return Streams(**arrays)


def _gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context: EGL, else OSMesa; VideoError naming what to install."""
    problems = []
    for backend in ("egl", "osmesa"):
        try:
            module = __import__(f"mujoco.{backend}", fromlist=["GLContext"])
            context = module.GLContext(width, height)
            context.make_current()
            return context
        except Exception as exc:  # each backend fails in its own way
            problems.append(f"{backend}: {type(exc).__name__}: {exc}")
    raise VideoError("no offscreen OpenGL context (" + "; ".join(problems) + "); install "
                     f"{GL_PACKAGES} (apt)")


def _scene_model(path: Path, width: int, height: int) -> Any:
    """The simulator's WAM with what a picture needs and the physics does not: a sky, a floor
    under the base, a light, an offscreen buffer of the video's size."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(path))
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.95, 0.96, 0.98],
                     rgb2=[0.65, 0.72, 0.8], width=64, height=64)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.82, 0.84, 0.86],
                     rgb2=[0.74, 0.76, 0.78], width=256, height=256)
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[8, 8])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05],
                            pos=[0.0, 0.0, FLOOR_Z], material="floor", contype=0,
                            conaffinity=0)
    spec.worldbody.add_light(pos=[0.5, -0.5, 2.5], dir=[-0.2, 0.2, -1.0],
                             diffuse=[0.7, 0.7, 0.7])
    model = spec.compile()
    model.vis.global_.offwidth, model.vis.global_.offheight = width, height
    model.vis.headlight.ambient[:] = 0.45
    model.vis.headlight.diffuse[:] = 0.5
    return model


def _at(stream: np.ndarray, t: float) -> np.ndarray | None:
    """The stream's point at time t (the last one before it), None if none."""
    i = int(np.searchsorted(stream[:, 0], t, side="right")) - 1
    return stream[i, 1:] if i >= 0 else None


def frames(streams: Streams, fps: float, speed: float, segments: list[dict[str, Any]],
           width: int = WIDTH, height: int = HEIGHT) -> Iterator[np.ndarray]:
    """RGB frames (height×width×3, uint8) of the run, one per 1/fps of video. ``segments``
    (the report's): the path drawn is the commanded one's, a window either side of now."""
    import mujoco

    from sim_bridge.wam import model_path

    model = _scene_model(model_path("end_effector"), width, height)
    data = mujoco.MjData(model)
    qadr = np.array([model.joint(n).qposadr[0] for n in JOINT_NAMES])
    context = _gl_context(width, height)
    try:
        scene = mujoco.MjvScene(model, maxgeom=2000)
        render = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, render)
        camera = mujoco.MjvCamera()
        # in front of the arm and to its left, a little above the default paths
        camera.lookat[:] = (0.3, 0.0, 0.2)
        camera.distance, camera.azimuth, camera.elevation = 1.7, 150.0, -15.0
        option = mujoco.MjvOption()
        viewport = mujoco.MjrRect(0, 0, width, height)
        pixels = np.empty((height, width, 3), dtype=np.uint8)
        end = float(streams.joints[-1, 0])
        for k in range(int(end * fps / speed) + 1):
            t = k * speed / fps
            q = _at(streams.joints, t)
            if q is None:
                continue
            data.qpos[qadr] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mjv_updateScene(model, data, option, None, camera,
                                   mujoco.mjtCatBit.mjCAT_ALL, scene)
            now = [g for g in segments if g["start"] <= t + 1e-9][-1:]
            span = ((max(t - now[0]["window_s"], now[0]["start"]),
                     min(t + now[0]["window_s"], now[0]["end"])) if now
                    else (t - DEFAULT_PATH_S, t + DEFAULT_PATH_S))
            _overlay(scene, streams, t, span)
            mujoco.mjr_render(viewport, scene, render)
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                               viewport, f"t = {t:.1f} s (x{speed:g})",
                               now[0]["name"] if now else "", render)
            mujoco.mjr_readPixels(pixels, None, viewport, render)
            yield np.flipud(pixels).copy()
    finally:
        context.free()


def _overlay(scene: Any, s: Streams, t: float, path_span: tuple[float, float]) -> None:
    """The desired path, the desired point, the tracked trail and the ball, as scene geoms."""
    import mujoco

    def add(kind: int, size: float, a: np.ndarray, b: np.ndarray | None,
            rgba: tuple[float, ...]) -> None:
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, kind, np.full(3, size), a, np.eye(3).ravel(), np.array(rgba))
        if b is not None:
            mujoco.mjv_connector(g, kind, size, a, b)
        scene.ngeom += 1

    def polyline(stream: np.ndarray, start: float, stop: float, width: float,
                 rgba: tuple[float, ...], most: int = 300) -> None:
        pts = stream[(stream[:, 0] >= start) & (stream[:, 0] <= stop), 1:]
        pts = pts[:: max(1, len(pts) // most)]
        for a, b in itertools.pairwise(pts):
            add(line, width, a, b, rgba)

    line = mujoco.mjtGeom.mjGEOM_LINE  # width in pixels; far cheaper to draw than capsules
    polyline(s.desired, *path_span, 2.0, (0.05, 0.05, 0.05, 1.0))
    polyline(s.tracked, t - TRAIL_S, t, 4.0, (0.9, 0.05, 0.05, 1.0), most=120)
    if (x_d := _at(s.desired, t)) is not None:
        add(mujoco.mjtGeom.mjGEOM_SPHERE, 0.015, x_d, None, (0.1, 0.75, 0.2, 1.0))
    ball, flange = _at(s.ball, t) if len(s.ball) else None, _at(s.flange, t)
    if ball is not None:
        add(mujoco.mjtGeom.mjGEOM_SPHERE, 0.02, ball, None, (0.85, 0.1, 0.1, 1.0))
        if flange is not None:
            add(line, 2.0, flange, ball, (0.3, 0.25, 0.2, 1.0))


def write_video(path: Path, images: Iterator[np.ndarray], fps: float) -> int:
    """Encode the frames to ``path`` (.mp4 or .gif); the number written."""
    n = 0
    if path.suffix == ".gif":
        from PIL import Image

        pictures = [Image.fromarray(f) for f in images]
        if pictures:
            pictures[0].save(path, save_all=True, append_images=pictures[1:],
                             duration=round(1000 / fps), loop=0)
        return len(pictures)
    import imageio_ffmpeg

    writer = None
    for frame in images:
        if writer is None:
            writer = imageio_ffmpeg.write_frames(str(path), (frame.shape[1], frame.shape[0]),
                                                 fps=fps, macro_block_size=1, quality=6)
            writer.send(None)
        writer.send(frame)
        n += 1
    if writer is not None:
        writer.close()
    return n
