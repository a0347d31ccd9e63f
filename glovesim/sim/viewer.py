"""The interactive MuJoCo viewer, opened only where a display exists.

mujoco.viewer.launch_passive without a display ends the whole process (GLFW aborts), which no
exception can catch: `display_available` checks DISPLAY / WAYLAND_DISPLAY first, and
`open_viewer` raises RenderError instead of launching. Teleop and the gymnasium environment's
render_mode="human" both open the viewer here.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco

from glovesim.errors import RenderError

__all__ = ["display_available", "open_viewer"]


def display_available() -> bool:
    """Whether an X or Wayland display is named in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(model: mujoco.MjModel, data: mujoco.MjData, *, frame: bool = True) -> Any:
    """The passive viewer on (model, data), its side panels hidden and (frame) its camera on
    the hand and the object (glovesim.sim.render.frame_subject). The caller calls .sync()
    after stepping and .close() at the end."""
    if not display_available():
        raise RenderError(
            "the viewer needs a display (DISPLAY or WAYLAND_DISPLAY is unset); run headless, "
            "or use render_mode='rgb_array' / --record-video"
        )
    import mujoco.viewer

    viewer = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    if frame:
        from glovesim.sim.render import frame_subject

        view = frame_subject(model, [data], margin=1.2)
        with viewer.lock():
            view.apply(viewer.cam)
    return viewer
