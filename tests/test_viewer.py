"""The interactive viewer is opened only where a display exists: without one, a clear error
instead of the process GLFW would end. (Under a real display: test_teleop, test_envs.)"""

from __future__ import annotations

import pytest

from glovesim.errors import RenderError
from glovesim.sim.hand import build_scene
from glovesim.sim.viewer import display_available, open_viewer


def test_display_available_reads_the_environment(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not display_available()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert display_available()
    monkeypatch.delenv("WAYLAND_DISPLAY")
    monkeypatch.setenv("DISPLAY", ":7")
    assert display_available()


def test_no_display_is_an_error_not_a_dead_process(monkeypatch) -> None:
    import mujoco

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    model = build_scene()
    with pytest.raises(RenderError, match="needs a display"):
        open_viewer(model, mujoco.MjData(model))
