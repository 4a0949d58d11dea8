"""``fwgp_report --video``: the arm of a bag, rendered offscreen by MuJoCo, to MP4 or GIF.

Each frame poses the simulator's own WAM model at the bag's ``joint_states`` (matched by joint
name; the last one at or before the frame's time) and draws in what the bag says around it:
the commanded path a window either side of now (black), the desired point (green), the tracked
point's last two seconds (red) and, when the ball is tracked, the ball and its string as
measured. Rendering needs an OpenGL context without a display: EGL, which Mesa's software
rasteriser provides with no GPU (about 50 ms a frame at 640×480 on one core of a 2-core VM).
MP4 is written by the ffmpeg that ``imageio-ffmpeg`` ships, GIF by Pillow.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from fwgp_ros.experiments.run_data import RunData
from fwgp_ros.kinematics.wam_dh import JOINT_NAMES

WIDTH, HEIGHT = 640, 480
TRAIL_S = 2.0  # s of the tracked point drawn behind it
DEFAULT_PATH_S = 10.0  # s of desired path drawn either side of now, with no command known
FLOOR_Z = -0.346  # m in wam_base: the bottom of the base's geometry
MAX_GIF_FRAMES = 1800  # a GIF holds every frame in memory (0.9 MB each at 640×480)
GL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"  # Debian/Ubuntu: what EGL rendering needs


class VideoError(Exception):
    """The video cannot be made (no OpenGL context, no joint states, too many GIF frames)."""


def frame_count(run: RunData, fps: float, speed: float) -> int:
    """Frames of the run's video: one per ``speed / fps`` s of its joint states."""
    if len(run.joints) == 0:
        raise VideoError(f"{run.label}: no joint_states of the WAM's joints, so no video")
    return int(run.joints[-1, 0] * fps / speed) + 1


def _gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context through EGL; VideoError naming what to install."""
    try:
        from mujoco.egl import GLContext

        context = GLContext(width, height)
        context.make_current()
    except Exception as exc:  # a missing library, no EGL display, no GL config
        raise VideoError(f"no offscreen OpenGL context through EGL ({type(exc).__name__}: "
                         f"{exc}); install {GL_PACKAGES} (apt)") from exc
    return context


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


def frames(run: RunData, fps: float, speed: float, segments: list[dict[str, Any]],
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
        for k in range(frame_count(run, fps, speed)):
            t = k * speed / fps
            q = _at(run.joints, t)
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
            _overlay(scene, run, t, span)
            mujoco.mjr_render(viewport, scene, render)
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                               viewport, f"t = {t:.1f} s (x{speed:g})",
                               now[0]["name"] if now else "", render)
            mujoco.mjr_readPixels(pixels, None, viewport, render)
            yield np.flipud(pixels).copy()
    finally:
        context.free()


def _overlay(scene: Any, run: RunData, t: float, path_span: tuple[float, float]) -> None:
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
    polyline(run.desired, *path_span, 2.0, (0.05, 0.05, 0.05, 1.0))
    polyline(run.actual, t - TRAIL_S, t, 4.0, (0.9, 0.05, 0.05, 1.0), most=120)
    if (x_d := _at(run.desired, t)) is not None:
        add(mujoco.mjtGeom.mjGEOM_SPHERE, 0.015, x_d, None, (0.1, 0.75, 0.2, 1.0))
    if len(run.flange):  # the ball is the tracked point: it and its string, as measured
        ball, flange = _at(run.actual, t), _at(run.flange, t)
        if ball is not None and flange is not None:
            add(mujoco.mjtGeom.mjGEOM_SPHERE, 0.02, ball, None, (0.85, 0.1, 0.1, 1.0))
            add(line, 2.0, flange, ball, (0.3, 0.25, 0.2, 1.0))


def write_video(path: Path, images: Iterator[np.ndarray], fps: float) -> int:
    """Encode the frames to ``path`` (.mp4 or .gif); the number written. GIF frame times are
    whole centiseconds: an fps that divides 100 (10, 20, 25, 50) plays at its true speed."""
    n = 0
    if path.suffix == ".gif":
        from PIL import Image

        pictures = [Image.fromarray(f) for f in images]
        if pictures:
            pictures[0].save(path, save_all=True, append_images=pictures[1:],
                             duration=10 * round(100 / fps), loop=0)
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
