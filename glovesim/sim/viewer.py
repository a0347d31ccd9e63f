"""The interactive MuJoCo viewer, opened only where a display exists.

mujoco.viewer.launch_passive without a display ends the whole process (GLFW aborts), which no
exception can catch: `display_available` checks DISPLAY / WAYLAND_DISPLAY first, and
`open_viewer` raises RenderError instead of launching. Teleop and the gymnasium environment's
render_mode="human" both open the viewer here.
"""

from __future__ import annotations

import os
import threading
from typing import Any

import mujoco

from glovesim.errors import RenderError

__all__ = ["Viewer", "display_available", "open_viewer"]

_CLOSE_WAIT_S = 10.0


def display_available() -> bool:
    """Whether an X or Wayland display is named in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Viewer:
    """A passive viewer whose close() waits for its window to go.

    mujoco.viewer runs the window in a daemon thread; a process that exits right after
    Handle.close() kills that thread mid-frame (a segfault or an X error at exit). close()
    here asks the window to close and joins the viewer's threads."""

    def __init__(self, handle: Any, threads: list[threading.Thread]) -> None:
        self.handle = handle
        self._threads = threads

    @property
    def cam(self) -> mujoco.MjvCamera:
        return self.handle.cam

    def lock(self) -> Any:
        return self.handle.lock()

    def is_running(self) -> bool:
        return bool(self.handle.is_running())

    def sync(self) -> None:
        self.handle.sync()

    def close(self) -> None:
        self.handle.close()
        for thread in self._threads:
            thread.join(timeout=_CLOSE_WAIT_S)


def open_viewer(model: mujoco.MjModel, data: mujoco.MjData, *, frame: bool = True) -> Viewer:
    """The passive viewer on (model, data), its side panels hidden and (frame) its camera on
    the hand and the object (glovesim.sim.camera.frame_subject). The caller calls .sync()
    after stepping and .close() at the end."""
    if not display_available():
        raise RenderError(
            "the viewer needs a display (DISPLAY or WAYLAND_DISPLAY is unset); run headless, "
            "or use render_mode='rgb_array' / --record-video"
        )
    import mujoco.viewer

    before = set(threading.enumerate())
    handle = mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    viewer = Viewer(handle, [t for t in threading.enumerate() if t not in before])
    if frame:
        from glovesim.sim.camera import frame_subject

        view = frame_subject(model, [data], margin=1.2)
        with viewer.lock():
            view.apply(viewer.cam)
    return viewer
