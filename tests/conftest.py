"""Shared fixtures: calibration sets built from known formulas, so tests can check recovery."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from glovesim.data import Recording
from glovesim.joints import FINGERS, JOINT_NAMES, abduction_joint, flexion_joints

# Per pattern: the closed-hand sensor vector its trials move towards.
FINAL_SENSORS = {
    "cylindrical": np.array([300.0, 700.0, 750.0, 720.0, 680.0]),
    "spherical": np.array([500.0, 500.0, 520.0, 480.0, 450.0]),
    "tip": np.array([650.0, 420.0, 200.0, 150.0, 120.0]),
}


def true_j2(pattern_index: int, sensor: np.ndarray) -> np.ndarray:
    """A known cubic per pattern (eq. 2)."""
    return 1e-7 * (pattern_index + 1) * sensor**3 - 1e-4 * sensor**2 + 0.1 * sensor + 2.0


def true_linear(pattern_index: int, finger_index: int, sensors: np.ndarray) -> np.ndarray:
    """A known regression on all five sensors per pattern (eq. 8)."""
    weights = 0.01 * (pattern_index + 1) * np.roll(np.arange(1.0, 6.0), finger_index)
    return sensors @ weights + 5.0 - finger_index


def make_calibration_set(
    patterns: tuple[str, ...] = ("cylindrical", "spherical", "tip"),
    trials: int = 8,
    samples: int = 60,
    seed: int = 0,
    noise: float = 3.0,
) -> Recording:
    """Open-to-close trials whose angles follow true_j2 / 2/3 / true_linear exactly."""
    rng = np.random.default_rng(seed)
    trial_names, pattern_names, times, sensor_rows = [], [], [], []
    angles: dict[str, list[np.ndarray]] = {j: [] for j in JOINT_NAMES}
    for p, pattern in enumerate(patterns):
        final = FINAL_SENSORS[pattern]
        for k in range(trials):
            t = np.linspace(0.0, 1.2 + 0.1 * k, samples)
            tau = t / t[-1]
            sensors = np.outer(tau, final * (1 + 0.05 * rng.standard_normal(5)))
            sensors += rng.normal(0.0, noise, sensors.shape) + 20.0
            for i, finger in enumerate(FINGERS):
                j1, j2, j3 = flexion_joints(finger)
                angles[j2].append(true_j2(p, sensors[:, i]))
                angles[j1].append(2.0 / 3.0 * angles[j2][-1])
                angles[j3].append(true_linear(p, i, sensors))
                angles[abduction_joint(finger)].append(0.02 * sensors[:, 0] - 3.0 * i)
            trial_names += [f"{pattern}_{k}"] * samples
            pattern_names += [pattern] * samples
            times.append(t)
            sensor_rows.append(sensors)
    return Recording(
        trial=np.array(trial_names, dtype=object),
        pattern=np.array(pattern_names, dtype=object),
        t=np.concatenate(times),
        sensors=np.vstack(sensor_rows),
        angles={j: np.concatenate(v) for j, v in angles.items()},
        source="<known formulas>",
    )


@pytest.fixture
def calibration_set() -> Recording:
    return make_calibration_set()


def collect(reader: Any, seconds: float, count: int | None = None) -> list:
    """Every sample a glove reader delivers within `seconds` (polling every 20 ms), or the
    first `count` of them if that many come sooner: a test that needs so many frames waits
    for them, not for a wall-clock window a loaded machine shortens."""
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end and (count is None or len(out) < count):
        sample = reader.poll(0.02)
        if sample is not None:
            out.append(sample)
    return out


# --- a virtual display for the viewer tests ------------------------------------------------------

SKIN_RGB = (0.93, 0.76, 0.66)  # mjcf/hand.xml's "skin" material


@pytest.fixture(scope="session")
def xvfb_display():
    """A private Xvfb server (the display number Xvfb picks itself, -displayfd), for tests of
    the MuJoCo viewer; skipped where Xvfb is not installed (.ci/run installs it)."""
    import os
    import select
    import shutil
    import subprocess

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    read_end, write_end = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write_end), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    try:
        ready, _, _ = select.select([read_end], [], [], 20.0)
        number = os.read(read_end, 64).decode().strip() if ready else ""
        if not number.isdigit():
            pytest.skip("Xvfb did not start")
        yield f":{number}"
    finally:
        os.close(read_end)
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def screenshot(display: str) -> np.ndarray:
    """The whole virtual screen as (H, W, 3) uint8 RGB, read with xwd (x11-apps)."""
    import shutil
    import struct
    import subprocess

    if shutil.which("xwd") is None:
        pytest.skip("xwd is not installed (apt-get install x11-apps)")
    dump = subprocess.run(
        ["xwd", "-root", "-silent", "-display", display],
        capture_output=True,
        check=True,
        timeout=30,
    ).stdout
    # XWD: a header of 25 big-endian 32-bit fields, the window name, the colour map, pixels.
    header = struct.unpack(">25I", dump[:100])
    header_size, width, height = header[0], header[4], header[5]
    byte_order, bits_per_pixel, bytes_per_line, colours = (
        header[7],
        header[11],
        header[12],
        header[19],
    )
    size = bits_per_pixel // 8
    start = header_size + 12 * colours
    rows = np.frombuffer(dump[start : start + bytes_per_line * height], dtype=np.uint8)
    pixels = rows.reshape(height, bytes_per_line)[:, : width * size].reshape(height, width, size)
    # TrueColor 0xRRGGBB: least significant byte first (byte_order 0) is B, G, R.
    return np.ascontiguousarray(pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., -3:])


def skin_pixels(image: np.ndarray) -> int:
    """How many pixels have the hand's skin colour (its hue, lit brighter or darker)."""
    rgb = image.astype(float)
    red = np.maximum(rgb[..., 0], 1.0)
    green_ratio = SKIN_RGB[1] / SKIN_RGB[0]
    blue_ratio = SKIN_RGB[2] / SKIN_RGB[0]
    skin = (
        (rgb[..., 0] > 100)
        & (np.abs(rgb[..., 1] / red - green_ratio) < 0.06)
        & (np.abs(rgb[..., 2] / red - blue_ratio) < 0.07)
    )
    return int(skin.sum())


# --- the experiment ----------------------------------------------------------------------------

EXPERIMENT_METHODS = ("paper", "synergy")


@pytest.fixture(scope="session")
def small_experiment(tmp_path_factory):
    """A two-subject run of `glovesim experiment` (paper, synergy; both protocols) and its
    report files, shared by the experiment test modules."""
    from glovesim.experiment import run_experiment

    out = tmp_path_factory.mktemp("experiment")
    result, paths = run_experiment(
        out,
        subjects=2,
        seed=3,
        trials=2,
        methods=EXPERIMENT_METHODS,
        protocol="both",
        progress=False,
    )
    return result, paths


def write_reference_file(path, seed: int) -> None:
    """An angles-only recording of one synthetic person (a stand-in for a CyberGlove file)."""
    from glovesim.data import write_recording
    from glovesim.subjects import make_subjects

    subject = make_subjects(1, seed)[0]
    rng = np.random.default_rng(seed)
    pieces = []
    for pattern in ("cylindrical", "spherical", "tip", "power", "precision"):
        for k in range(2):
            t, angles = subject.motion(pattern, rng)
            pieces.append(
                Recording(
                    trial=[f"{pattern}_{k}"] * len(t),
                    pattern=[pattern] * len(t),
                    t=t,
                    angles=angles,
                )
            )
    write_recording(path, Recording.concatenate(pieces), decimals=3)
