"""Pictures and videos of a grasp, rendered offscreen (EGL on the CPU, no display needed).

Like the paper's Figures 9 and 10: the simulated hand holding its object, and beside it (or
ghosted over it) the reference posture the glove should have produced, where the source has one.

Call contract (what `glovesim run --render` uses)::

    from glovesim.sim.render import render_picture, render_video, render_file

    render_picture(model, qpos, "grasp.png", reference_qpos=None)
    render_video(model, qpos_frames, "grasp.mp4", fps=30, reference_frames=None)
    render_file(model, qpos_frames, "grasp.png|.mp4|.gif", fps=30, reference_frames=None)

- `model`: the scenario's compiled `mujoco.MjModel` (hand + object + table); it is not modified.
- `qpos`: one state, shape (nq,); `qpos_frames`: shape (T, nq), one row per video frame.
- `reference_qpos` / `reference_frames`: the same shapes, holding the reference posture. Only the
  hand's canonical joints (glovesim.joints.JOINT_NAMES) are taken from it; everything else
  (object, free wrist joints) comes from the simulated state, so the reference hand sits where
  the simulated one is. A single (nq,) reference is used for every frame of a video.
- `mocap_pos` / `mocap_quat` (optional, (nmocap, 3) / (nmocap, 4), or per frame with a leading T
  axis for videos): where the mocap wrist is; without them the model's defaults are used.
- `layout`: "side" (default: two labelled panels, "simulated" | "reference") or "ghost" (a
  translucent reference hand over the simulated one). Without a reference: one panel.
- `render_file` picks by suffix: .png -> picture of the last frame, .mp4 / .gif -> video.
- Files are written atomically; all functions return the written path.
- Any failure of the GL backend raises glovesim.errors.RenderError (a GlovesimError).

Light scene by design: reflections always off; videos render without shadows (an 8192
shadow map costs about 0.5 s a frame on this CPU, without it a 640x480 frame takes about
40 ms), pictures with an 8192 map (one frame: the cost is a fraction of a second).
The camera frames the hand and the object from their bounding box, looking from the fingertip
and thumb side of the hand (glovesim.sim.camera), unless `camera` names a camera of the model or
is a CameraView.
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

# MuJoCo picks its GL backend when first imported: set EGL before that, here too.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from glovesim.atomic import atomic_path
from glovesim.errors import RenderError
from glovesim.sim.camera import CameraView, frame_subject, hand_geoms, hand_joint_addresses

__all__ = [
    "LAYOUTS",
    "PICTURE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "Renderer",
    "render_file",
    "render_picture",
    "render_video",
]

LAYOUTS: tuple[str, ...] = ("side", "ghost")
PICTURE_SUFFIXES: tuple[str, ...] = (".png",)
VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".gif")

# Violet for the reference hand: unlike skin and unlike the objects (red can, orange and green
# balls, blue book, dark key).
_GHOST_RGBA = np.array([0.72, 0.35, 0.95, 0.4], dtype=np.float32)
# A ghost geom that moved less than this from its simulated twin is left out, so coincident
# surfaces (the palm) do not z-fight.
_GHOST_MIN_SHIFT = 1e-4
# The shadow map of pictures (shadows on): about 0.5 s a frame here, fine for one picture,
# too slow for video (which renders without shadows).
_SHADOW_SIZE = 8192
# Every field of an MjvGeom, to move one within the scene's geom array.
_GEOM_FIELDS: tuple[str, ...] = tuple(
    name for name in dir(mujoco.MjvGeom) if not name.startswith("_")
)


def _gl_context_class(backend: str) -> Any:
    # mujoco.Renderer would use the backend chosen when mujoco was first imported, which may be
    # GLFW if another module imported mujoco before MUJOCO_GL was set; pick it ourselves.
    if backend in ("egl", ""):
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend in ("glfw", "glx", "enable", "enabled", "on", "true", "1"):
        from mujoco.glfw import GLContext
    else:
        raise RenderError(f"MUJOCO_GL={backend!r} is not a rendering backend (use egl)")
    return GLContext


class Renderer:
    """An offscreen MuJoCo renderer with light settings, usable as a context manager.

    shadows: the lights' shadows (8192 map); samples: multisampling anti-aliasing (None: the
    model's visual/quality/offsamples, MuJoCo's default 4).

    `render(data, view, ghost=None, label=None)` returns an (height, width, 3) uint8 image."""

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        *,
        shadows: bool = False,
        samples: int | None = None,
    ) -> None:
        if width <= 0 or height <= 0:
            raise RenderError(f"image size must be positive, got {width}x{height}")
        # A copy: the offscreen buffer size and the shadow map live in the model.
        self.model = copy.copy(model)
        self.model.vis.global_.offwidth = max(width, self.model.vis.global_.offwidth)
        self.model.vis.global_.offheight = max(height, self.model.vis.global_.offheight)
        if samples is not None:
            # Multisampling is most of a frame's cost on the CPU: 4 samples about 4x none.
            self.model.vis.quality.offsamples = max(0, int(samples))
        if shadows:
            # Smaller maps leave shadow acne on the capsules and jagged shadows; a deeper light
            # frustum than MuJoCo's default (1 x extent) removes the acne it otherwise leaves
            # on the table at the frustum's edge.
            self.model.vis.quality.shadowsize = _SHADOW_SIZE
            self.model.vis.map.shadowclip = max(float(self.model.vis.map.shadowclip), 2.0)
        self.width = width
        self.height = height
        self._gl: Any = None
        self._context: mujoco.MjrContext | None = None
        backend = os.environ.get("MUJOCO_GL", "egl").lower().strip()
        try:
            self._gl = _gl_context_class(backend)(width, height)
            self._gl.make_current()
            # Labels about a twentieth of the image high.
            scales = mujoco.mjtFontScale
            font = (
                scales.mjFONTSCALE_200
                if height >= 600
                else scales.mjFONTSCALE_150
                if height >= 400
                else scales.mjFONTSCALE_100
            )
            self._context = mujoco.MjrContext(self.model, font)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        except RenderError:
            self.close()
            raise
        except Exception as error:  # the backends fail with ImportError, RuntimeError, ...
            self.close()
            raise RenderError(
                f"offscreen rendering is unavailable (MUJOCO_GL={backend}): "
                f"{type(error).__name__}: {error}"
            ) from error
        self._scene = mujoco.MjvScene(self.model, maxgeom=4 * self.model.ngeom + 200)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._context is not None:
            self._context.free()
            self._context = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def _set_camera(self, view: CameraView | str) -> None:
        if isinstance(view, CameraView):
            view.apply(self._camera)
            return
        camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, view)
        if camera_id < 0:
            raise RenderError(f"the model has no camera named '{view}'")
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = camera_id

    def render(
        self,
        data: mujoco.MjData,
        view: CameraView | str,
        *,
        ghost: mujoco.MjData | None = None,
        ghost_geoms: np.ndarray | None = None,
        label: str | None = None,
        caption: str | None = None,
    ) -> np.ndarray:
        """Render `data`; with `ghost`, add its geoms listed in `ghost_geoms` translucently.
        label: a title at the top left; caption: a line at the bottom left (the outcome)."""
        if self._context is None:
            raise RenderError("the renderer is closed")
        self._gl.make_current()
        self._set_camera(view)
        catmask = mujoco.mjtCatBit.mjCAT_ALL
        scene = self._scene
        mujoco.mjv_updateScene(
            self.model, data, self._option, self._perturb, self._camera, catmask, scene
        )
        if ghost is not None:
            self._add_ghost(data, ghost, ghost_geoms)
        mujoco.mjr_render(self._viewport, scene, self._context)
        if label:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_BIG,
                mujoco.mjtGridPos.mjGRID_TOPLEFT,
                self._viewport,
                label,
                "",
                self._context,
            )
        if caption:
            mujoco.mjr_overlay(
                mujoco.mjtFont.mjFONT_NORMAL,
                mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
                self._viewport,
                caption,
                "",
                self._context,
            )
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._context)
        return np.flipud(self._pixels).copy()

    def _add_ghost(
        self, data: mujoco.MjData, ghost: mujoco.MjData, geoms: np.ndarray | None
    ) -> None:
        scene = self._scene
        start = scene.ngeom
        mujoco.mjv_addGeoms(
            self.model, ghost, self._option, self._perturb, mujoco.mjtCatBit.mjCAT_ALL, scene
        )
        keep = set(range(self.model.ngeom)) if geoms is None else {int(g) for g in geoms}
        shift = np.linalg.norm(ghost.geom_xpos - data.geom_xpos, axis=1)
        moved = np.array(
            [
                np.linalg.norm(ghost.geom_xmat[g] - data.geom_xmat[g]) > 1e-3
                or shift[g] > _GHOST_MIN_SHIFT
                for g in range(self.model.ngeom)
            ]
        )
        write = start
        for index in range(start, scene.ngeom):
            geom = scene.geoms[index]
            if geom.objtype != mujoco.mjtObj.mjOBJ_GEOM or geom.objid not in keep:
                continue
            if not moved[geom.objid]:
                continue
            if write != index:
                target = scene.geoms[write]
                for field in _GEOM_FIELDS:
                    value = getattr(geom, field)
                    if isinstance(value, np.ndarray):
                        getattr(target, field)[...] = value
                    else:
                        setattr(target, field, value)
                geom = target
            geom.rgba[:] = _GHOST_RGBA
            geom.matid = -1
            geom.texid = -1
            geom.transparent = 1
            geom.castshadow = 0
            write += 1
        scene.ngeom = write


# --- pictures and videos -------------------------------------------------------------------


def _as_frames(array: Any, nq: int, name: str) -> np.ndarray:
    frames = np.asarray(array, dtype=float)
    if frames.ndim == 1:
        frames = frames[None, :]
    if frames.ndim != 2 or frames.shape[1] != nq:
        raise RenderError(f"{name} must have {nq} columns (the model's nq), got {frames.shape}")
    if not np.all(np.isfinite(frames)):
        raise RenderError(f"{name} holds NaN or infinite values")
    return frames


def _per_frame(array: Any, count: int, width: int, name: str, nmocap: int) -> np.ndarray | None:
    if array is None or nmocap == 0:
        return None
    values = np.asarray(array, dtype=float)
    if values.ndim == 2:
        values = np.broadcast_to(values, (count, *values.shape))
    if values.shape != (count, nmocap, width):
        raise RenderError(
            f"{name} must have shape ({count}, {nmocap}, {width}), got {values.shape}"
        )
    return values


class _Scenes:
    """Simulated and reference states for each frame, set into MjData for rendering."""

    def __init__(
        self,
        model: mujoco.MjModel,
        qpos: np.ndarray,
        reference: np.ndarray | None,
        mocap_pos: np.ndarray | None,
        mocap_quat: np.ndarray | None,
    ) -> None:
        self.model = model
        self.qpos = qpos
        self.reference = reference
        self.mocap_pos = mocap_pos
        self.mocap_quat = mocap_quat
        self.hand_qpos = hand_joint_addresses(model)
        self.hand_geoms = hand_geoms(model)
        self.data = mujoco.MjData(model)
        self.ghost = mujoco.MjData(model) if reference is not None else None

    def __len__(self) -> int:
        return len(self.qpos)

    def _set(self, data: mujoco.MjData, qpos: np.ndarray, index: int) -> None:
        data.qpos[:] = qpos
        if self.mocap_pos is not None:
            data.mocap_pos[:] = self.mocap_pos[index]
        if self.mocap_quat is not None:
            data.mocap_quat[:] = self.mocap_quat[index]
        # Kinematics is all a picture needs; no forces, so no contact solve.
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)

    def set(self, index: int) -> None:
        self._set(self.data, self.qpos[index], index)
        if self.ghost is not None and self.reference is not None:
            qpos = self.qpos[index].copy()
            reference = self.reference[min(index, len(self.reference) - 1)]
            qpos[self.hand_qpos] = reference[self.hand_qpos]
            self._set(self.ghost, qpos, index)

    def views(self, index: int) -> list[mujoco.MjData]:
        self.set(index)
        views = [copy.copy(self.data)]
        if self.ghost is not None:
            views.append(copy.copy(self.ghost))
        return views


def _compose(
    renderer: Renderer,
    scenes: _Scenes,
    index: int,
    view: CameraView | str,
    layout: str,
    caption: str | None = None,
) -> np.ndarray:
    scenes.set(index)
    if scenes.ghost is None:
        return renderer.render(scenes.data, view, caption=caption)
    if layout == "ghost":
        return renderer.render(
            scenes.data,
            view,
            ghost=scenes.ghost,
            ghost_geoms=scenes.hand_geoms,
            label="violet: reference",
            caption=caption,
        )
    simulated = renderer.render(scenes.data, view, label="simulated", caption=caption)
    reference = renderer.render(scenes.ghost, view, label="reference")
    gap = np.full((simulated.shape[0], 4, 3), 255, dtype=np.uint8)
    return np.concatenate([simulated, gap, reference], axis=1)


def _prepare(
    model: mujoco.MjModel,
    qpos: Any,
    reference: Any,
    mocap_pos: Any,
    mocap_quat: Any,
    layout: str,
) -> _Scenes:
    if layout not in LAYOUTS:
        raise RenderError(f"unknown layout '{layout}' (known: {', '.join(LAYOUTS)})")
    frames = _as_frames(qpos, model.nq, "qpos")
    reference_frames = None if reference is None else _as_frames(reference, model.nq, "reference")
    if reference_frames is not None and len(reference_frames) not in (1, len(frames)):
        raise RenderError(
            f"reference has {len(reference_frames)} frames; the simulation has {len(frames)}"
        )
    return _Scenes(
        model,
        frames,
        reference_frames,
        _per_frame(mocap_pos, len(frames), 3, "mocap_pos", model.nmocap),
        _per_frame(mocap_quat, len(frames), 4, "mocap_quat", model.nmocap),
    )


def _view_for(
    scenes: _Scenes,
    camera: str | CameraView | None,
    azimuth: float | None,
    elevation: float,
    aspect: float,
) -> CameraView | str:
    if camera is not None:
        return camera
    picks = sorted({0, len(scenes) // 2, len(scenes) - 1})
    datas = [d for i in picks for d in scenes.views(i)]
    return frame_subject(scenes.model, datas, azimuth=azimuth, elevation=elevation, aspect=aspect)


def _tracking_views(
    scenes: _Scenes,
    camera: str | CameraView | None,
    azimuth: float | None,
    elevation: float,
    aspect: float,
    fps: float,
) -> list[CameraView | str]:
    """One view per frame: a camera that follows the subject (lookat smoothed over about half
    a second) at one distance, the least that holds the subject in every frame. Tighter than a
    fixed camera that must hold the whole lift."""
    if camera is not None:
        return [camera] * len(scenes)
    first = frame_subject(
        scenes.model, scenes.views(0), azimuth=azimuth, elevation=elevation, aspect=aspect
    )
    views = [
        frame_subject(
            scenes.model, scenes.views(i), azimuth=first.azimuth, elevation=elevation,
            aspect=aspect,
        )
        for i in range(len(scenes))
    ]  # fmt: skip
    distance = max(view.distance for view in views)
    centres = np.array([view.lookat for view in views])
    half = max(1, round(0.25 * fps))
    padded = np.concatenate([centres[:1].repeat(half, 0), centres, centres[-1:].repeat(half, 0)])
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    smooth = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)], 1)
    return [
        CameraView(tuple(float(c) for c in centre), distance, first.azimuth, elevation)
        for centre in smooth
    ]


def render_picture(
    model: mujoco.MjModel,
    qpos: Any,
    path: str | Path,
    *,
    reference_qpos: Any = None,
    mocap_pos: Any = None,
    mocap_quat: Any = None,
    layout: str = "side",
    width: int = 960,
    height: int = 720,
    camera: str | CameraView | None = None,
    azimuth: float | None = None,
    elevation: float = -25.0,
    shadows: bool = True,
    caption: str | None = None,
) -> Path:
    """Write a PNG of one state (the held grasp), with the reference posture where given.

    qpos may hold several states (T, nq): the camera frames all of them (the object on the
    table and lifted, so the lift shows) and the picture is of the last. caption: a line at
    the bottom (the run's outcome)."""
    target = Path(path)
    if target.suffix.lower() not in PICTURE_SUFFIXES:
        raise RenderError(f"{target}: a picture must be a .png file")
    scenes = _prepare(model, qpos, reference_qpos, mocap_pos, mocap_quat, layout)
    view = _view_for(scenes, camera, azimuth, elevation, width / height)
    with Renderer(scenes.model, width, height, shadows=shadows) as renderer:
        image = _compose(renderer, scenes, len(scenes) - 1, view, layout, caption)
    import imageio.v2 as imageio

    with atomic_path(target) as tmp:
        imageio.imwrite(tmp, image, format="PNG")
    return target


def render_video(
    model: mujoco.MjModel,
    qpos_frames: Any,
    path: str | Path,
    fps: float,
    *,
    reference_frames: Any = None,
    mocap_pos: Any = None,
    mocap_quat: Any = None,
    layout: str = "side",
    width: int | None = None,
    height: int | None = None,
    camera: str | CameraView | None = None,
    azimuth: float | None = None,
    elevation: float = -25.0,
    shadows: bool = False,
    samples: int = 2,
    caption: str | None = None,
) -> Path:
    """Write an MP4 (H.264) or GIF with one image per row of `qpos_frames`, played at `fps`.

    Panel size default: 640x480 for MP4, 400x300 for GIF (GIF encoding is slow and large)."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise RenderError(f"{target}: a video must be a .mp4 or .gif file")
    default = (640, 480) if suffix == ".mp4" else (400, 300)
    width = default[0] if width is None else width
    height = default[1] if height is None else height
    if not (math.isfinite(fps) and fps > 0):
        raise RenderError(f"fps must be a positive number, got {fps}")
    if suffix == ".mp4" and (width % 2 or height % 2):
        # H.264 in yuv420p stores colour at half resolution: even sizes only.
        raise RenderError(f"an MP4 needs an even width and height, got {width}x{height}")
    scenes = _prepare(model, qpos_frames, reference_frames, mocap_pos, mocap_quat, layout)
    views = _tracking_views(scenes, camera, azimuth, elevation, width / height, fps)
    with (
        Renderer(scenes.model, width, height, shadows=shadows, samples=samples) as renderer,
        atomic_path(target) as tmp,
    ):
        if suffix == ".mp4":
            _write_mp4(tmp, renderer, scenes, views, layout, fps, caption)
        else:
            frames = [
                _compose(renderer, scenes, i, views[i], layout, caption) for i in range(len(scenes))
            ]
            import imageio.v2 as imageio

            imageio.mimwrite(tmp, frames, format="GIF", duration=1000.0 / fps, loop=0)
    return target


def _write_mp4(
    tmp: Path,
    renderer: Renderer,
    scenes: _Scenes,
    views: Sequence[CameraView | str],
    layout: str,
    fps: float,
    caption: str | None = None,
) -> None:
    import imageio_ffmpeg

    writer = None
    try:
        for index in range(len(scenes)):
            image = _compose(renderer, scenes, index, views[index], layout, caption)
            if writer is None:
                height, width = image.shape[:2]
                writer = imageio_ffmpeg.write_frames(
                    str(tmp),
                    (width, height),
                    fps=fps,
                    codec="libx264",
                    quality=7,
                    macro_block_size=2,
                    # The temporary name ends in .tmp: name the container explicitly.
                    output_params=["-f", "mp4", "-movflags", "+faststart"],
                    ffmpeg_log_level="error",
                )
                writer.send(None)
            writer.send(np.ascontiguousarray(image))
    finally:
        if writer is not None:
            writer.close()


def render_file(
    model: mujoco.MjModel,
    qpos_frames: Any,
    path: str | Path,
    fps: float = 30.0,
    *,
    reference_frames: Any = None,
    **options: Any,
) -> Path:
    """A picture (.png: the last frame) or a video (.mp4, .gif: every frame), by suffix."""
    suffix = Path(path).suffix.lower()
    if suffix in PICTURE_SUFFIXES:
        frames = _as_frames(qpos_frames, model.nq, "qpos")
        reference = None
        if reference_frames is not None:
            reference = _as_frames(reference_frames, model.nq, "reference")[-1]
        index = len(frames) - 1
        for key in ("mocap_pos", "mocap_quat"):
            value = options.get(key)
            if value is not None and np.ndim(value) == 3:
                options[key] = np.asarray(value)[index]
        return render_picture(model, frames[-1], path, reference_qpos=reference, **options)
    if suffix in VIDEO_SUFFIXES:
        return render_video(
            model, qpos_frames, path, fps, reference_frames=reference_frames, **options
        )
    raise RenderError(f"{path}: render to a .png picture or a .mp4 / .gif video")
