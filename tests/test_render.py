"""Offscreen pictures and videos: written whole, not blank, with the reference panel when given."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest

from glovesim.errors import GlovesimError, RenderError
from glovesim.joints import JOINT_NAMES
from glovesim.sim.hand import ObjectPlacement, build_scene, hand_qpos
from glovesim.sim.render import (
    Renderer,
    render_file,
    render_picture,
    render_video,
)

FLEXION = [name for name in JOINT_NAMES if not name.endswith("_abd")]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    # The can standing on the table beside the hand, as in the power grasp.
    return build_scene(
        placement=ObjectPlacement("can", (0.40, -0.02, 0.72 + 0.061)), hand_pos=(0.30, 0.0, 0.80)
    )


@pytest.fixture(scope="module", autouse=True)
def _needs_gl(model: mujoco.MjModel) -> None:
    try:
        with Renderer(model, 16, 16):
            pass
    except RenderError as error:
        pytest.skip(f"offscreen rendering unavailable here: {error}")


def _posture(model: mujoco.MjModel, degrees: float) -> np.ndarray:
    qpos = model.qpos0.copy()
    hand_qpos(model, qpos, dict.fromkeys(FLEXION, degrees))
    return qpos


def test_picture_is_written_and_not_blank(model: mujoco.MjModel, tmp_path: Path) -> None:
    path = render_picture(
        model, _posture(model, 30.0), tmp_path / "grasp.png", width=320, height=240
    )
    image = imageio.imread(path)
    assert image.shape == (240, 320, 3)
    assert image.std() > 10.0
    # Only the picture: the temporary file was renamed, not left beside it.
    assert [p.name for p in tmp_path.iterdir()] == ["grasp.png"]


def test_reference_panel_sits_beside_the_simulated_one(
    model: mujoco.MjModel, tmp_path: Path
) -> None:
    simulated = _posture(model, 0.0)
    reference = _posture(model, 80.0)
    path = render_picture(
        model, simulated, tmp_path / "side.png", reference_qpos=reference, width=320, height=240
    )
    image = imageio.imread(path).astype(float)
    assert image.shape == (240, 2 * 320 + 4, 3)
    left, right = image[:, :320], image[:, -320:]
    assert left.std() > 10.0 and right.std() > 10.0
    # Same camera, same object: the panels differ where the fingers differ.
    assert np.abs(left - right).mean() > 1.0
    # The same reference as the simulated posture gives two equal panels up to the labels.
    same = render_picture(
        model, simulated, tmp_path / "same.png", reference_qpos=simulated, width=320, height=240
    )
    twin = imageio.imread(same).astype(float)
    below_labels = slice(60, None)
    assert np.abs(twin[below_labels, :320] - twin[below_labels, -320:]).mean() < 0.5


def test_ghost_adds_the_reference_hand(model: mujoco.MjModel, tmp_path: Path) -> None:
    # Fingers bent away from the can so the ghost is not hidden inside the object.
    simulated = _posture(model, 0.0)
    reference = model.qpos0.copy()
    hand_qpos(model, reference, {"index_mcp": -20.0, "middle_mcp": -20.0, "thumb_abd": 70.0})
    plain = imageio.imread(
        render_picture(model, simulated, tmp_path / "plain.png", width=320, height=240)
    ).astype(float)
    ghost = imageio.imread(
        render_picture(
            model,
            simulated,
            tmp_path / "ghost.png",
            reference_qpos=reference,
            layout="ghost",
            width=320,
            height=240,
        )
    ).astype(float)
    assert ghost.shape == plain.shape
    changed = np.abs(ghost - plain).max(axis=2) > 20
    assert changed[60:].sum() > 50  # ghost pixels below the label
    # The ghost is violet: where it appears, blue outweighs green more than before (skin, the
    # table and the red can all have less blue than green).
    bluer = (ghost[..., 2] - ghost[..., 1]) - (plain[..., 2] - plain[..., 1])
    assert bluer[60:][changed[60:]].mean() > 10


def _mp4_frames(path: Path) -> list[np.ndarray]:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_short_video_is_written(model: mujoco.MjModel, tmp_path: Path, suffix: str) -> None:
    frames = np.array([_posture(model, angle) for angle in np.linspace(0.0, 60.0, 8)])
    path = render_video(
        model,
        frames,
        tmp_path / f"grasp{suffix}",
        fps=20,
        reference_frames=frames[-1],
        width=160,
        height=128,
    )
    assert path.stat().st_size > 1000
    images = imageio.mimread(path) if suffix == ".gif" else _mp4_frames(path)
    assert len(images) == 8
    assert images[0].shape[:2] == (128, 2 * 160 + 4)
    first, last = np.asarray(images[0], float), np.asarray(images[-1], float)
    assert first.std() > 5.0
    assert np.abs(first - last).mean() > 0.5  # the fingers moved


def test_render_file_dispatches_by_suffix(model: mujoco.MjModel, tmp_path: Path) -> None:
    frames = np.array([_posture(model, a) for a in (0.0, 45.0)])
    picture = render_file(model, frames, tmp_path / "last.png", width=160, height=128)
    assert imageio.imread(picture).shape == (128, 160, 3)
    with pytest.raises(RenderError, match=r"\.png picture"):
        render_file(model, frames, tmp_path / "film.avi")


def test_bad_input_is_a_clear_error_and_writes_nothing(
    model: mujoco.MjModel, tmp_path: Path
) -> None:
    with pytest.raises(GlovesimError, match="columns"):
        render_picture(model, np.zeros(3), tmp_path / "bad.png")
    nan = model.qpos0.copy()
    nan[0] = np.nan
    with pytest.raises(RenderError, match="NaN"):
        render_picture(model, nan, tmp_path / "bad.png")
    with pytest.raises(RenderError, match="layout"):
        render_picture(model, model.qpos0, tmp_path / "bad.png", layout="mosaic")
    with pytest.raises(RenderError, match="camera"):
        render_picture(model, model.qpos0, tmp_path / "bad.png", camera="nowhere")
    assert list(tmp_path.iterdir()) == []


def test_unusable_gl_backend_is_a_render_error(
    model: mujoco.MjModel, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MUJOCO_GL", "no-such-backend")
    with pytest.raises(RenderError, match="MUJOCO_GL"):
        render_picture(model, model.qpos0, tmp_path / "never.png")
    assert list(tmp_path.iterdir()) == []
