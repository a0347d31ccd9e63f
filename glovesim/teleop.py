"""Live teleoperation: glove frames -> calibrated estimator -> the MuJoCo hand's actuators.

The loop is single-threaded on purpose: it waits on the serial port (select) only until the
next physics step is due, so a frame's joint targets are written to `data.ctrl` within
microseconds of its bytes arriving, and physics runs in real time between frames. When the
glove drops out, the targets stay as they were (the hand holds its last pose) while the reader
looks for the port; frames resume when it returns.

The viewer (mujoco.viewer.launch_passive) is used only when a display exists: without one it
ends the whole process, which no exception can catch, so DISPLAY / WAYLAND_DISPLAY is checked
first and the loop runs headless otherwise.
"""

from __future__ import annotations

import gc
import os
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from glovesim.errors import GlovesimError

__all__ = ["TeleopSummary", "display_available", "run_teleop"]

STATUS_EVERY_S = 0.5
AWAY_AFTER_S = 0.25  # no frame for this long: the status line says the pose is held


def display_available() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@dataclass
class TeleopSummary:
    frames: int = 0
    seconds: float = 0.0
    sim_steps: int = 0
    dropouts: int = 0  # times the glove went away (the hand held its pose)
    clamped: int = 0
    viewer: bool = False
    latencies_s: list[float] = field(default_factory=list)  # read -> ctrl written, per frame
    final_ctrl: np.ndarray | None = None  # data.ctrl when the session ended
    final_qpos: np.ndarray | None = None
    reader: dict[str, Any] = field(default_factory=dict)

    def latency_ms(self, q: float) -> float | None:
        if not self.latencies_s:
            return None
        return float(np.quantile(self.latencies_s, q)) * 1000.0

    def line(self) -> str:
        med, p99 = self.latency_ms(0.5), self.latency_ms(0.99)
        latency = "-" if med is None else f"median {med:.3f} ms, p99 {p99:.3f} ms"
        r = self.reader
        return (
            f"teleop: {self.frames} frames in {self.seconds:.1f} s "
            f"({r.get('rate_hz') or '-'} Hz glove clock); read->actuator {latency}; "
            f"dropped {r.get('dropped', 0)}, CRC errors {r.get('crc_errors', 0)}, "
            f"dropouts {self.dropouts}, reconnects {r.get('reconnects', 0)}, "
            f"clamped frames {self.clamped}; {'viewer' if self.viewer else 'headless'}"
        )


def _scene(scenario: str | Path | None) -> Any:
    """The hand alone, or a scenario's scene: its object where the file puts it and the hand at
    its pose (a "held" object stays held: the live session has no release phase)."""
    from glovesim.sim.hand import NOMINAL_HAND_LENGTH_M, ObjectPlacement, build_scene

    if scenario is None:
        return build_scene()
    from glovesim.sim.runner import euler_quat
    from glovesim.sim.scenario import load_scenario

    loaded = load_scenario(scenario)
    length_mm = loaded.hand.length_mm
    hand_length_m = length_mm / 1000.0 if length_mm else NOMINAL_HAND_LENGTH_M
    scale = hand_length_m / NOMINAL_HAND_LENGTH_M
    object_pos = np.asarray(loaded.object.position, dtype=float)
    placement = ObjectPlacement(
        name=loaded.object.name,
        pos=tuple(object_pos),
        quat=tuple(euler_quat(loaded.object.euler)),
        support=loaded.object.support,
    )
    return build_scene(
        hand_length_m,
        placement,
        hand_pos=object_pos + scale * np.asarray(loaded.hand.offset),
        hand_quat=euler_quat(loaded.hand.euler),
    )


def run_teleop(
    port: str | None,
    calibration: str | Path,
    *,
    scenario: str | Path | None = None,
    headless: bool = False,
    duration: float | None = None,
    settings: Any = None,
    status: Callable[[str], None] | None = None,
    on_ctrl: Callable[[Any, float], None] | None = None,
) -> TeleopSummary:
    """Drive the hand from the glove until `duration` seconds, Ctrl-C or the viewer closing.

    `on_ctrl(sample, t)` is called after each frame's targets are written (t: time.monotonic()),
    for tests and the latency benchmark."""
    import mujoco

    from glovesim.calibration import load_calibration
    from glovesim.glove.serial_reader import GloveReader, ReaderSettings
    from glovesim.limits import MAX_DURATION_S, check_number
    from glovesim.sim.hand import HandActuators

    if duration is not None:
        check_number(duration, "--duration", low=0.0, low_open=True, high=MAX_DURATION_S, unit="s")
    estimator = load_calibration(calibration)
    model = _scene(scenario)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    names = [
        n
        for n in estimator.joint_names
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) >= 0
    ]
    if not names:
        raise GlovesimError(f"{calibration}: estimates no joint the hand has an actuator for")
    columns = np.asarray([estimator.joint_names.index(n) for n in names], dtype=np.intp)
    actuators = HandActuators(model, names)
    reader = GloveReader(port, settings or ReaderSettings(mode=5))
    if reader.settings.mode not in (1, 3, 5):
        raise GlovesimError(f"mode {reader.settings.mode} carries no finger values")
    summary = TeleopSummary(viewer=not headless and display_available())
    latencies: deque[float] = deque(maxlen=2000)
    dt = float(model.opt.timestep)
    reader.open()
    # Everything built so far lives as long as the session: keep it out of the collector's
    # way, so a full collection in the loop does not walk MuJoCo's and numpy's objects.
    gc.collect()
    gc.freeze()
    viewer = None
    try:
        if summary.viewer:
            import mujoco.viewer

            viewer = mujoco.viewer.launch_passive(model, data)
        start = time.monotonic()
        next_status = start + STATUS_EVERY_S
        next_sync = start
        last_frame = start
        away = False
        while True:
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            if viewer is not None and not viewer.is_running():
                break
            due = start + (summary.sim_steps + 1) * dt
            sample = reader.poll(min(max(0.0, due - now), 0.01))
            while sample is not None:
                estimate = estimator.estimate_frame(sample.fingers)
                actuators.apply_vector(data, estimate.angles[columns])
                t_ctrl = time.monotonic()
                latency = t_ctrl - sample.host_time
                latencies.append(latency)
                summary.latencies_s.append(latency)
                summary.frames += 1
                summary.clamped += bool(estimate.clamped)
                last_frame = t_ctrl
                if on_ctrl is not None:
                    on_ctrl(sample, t_ctrl)
                sample = reader.poll(0.0)
            now = time.monotonic()
            was_away = away
            away = now - last_frame > AWAY_AFTER_S
            if away != was_away:
                next_status = now  # say at once that the pose is held, or live again
                summary.dropouts += away
            # physics in real time; after a long pause do not try to catch up all at once
            behind = int((now - start) / dt) - summary.sim_steps
            for _ in range(min(behind, 50)):
                mujoco.mj_step(model, data)
                summary.sim_steps += 1
            if behind > 50:
                summary.sim_steps += behind - 50
            if viewer is not None and now >= next_sync:
                viewer.sync()
                next_sync = now + 1.0 / 60.0
            if status is not None and now >= next_status:
                next_status = now + STATUS_EVERY_S
                st = reader.stats
                rate = f"{st.rate_hz:6.1f} Hz" if st.rate_hz else "    - Hz"
                if latencies:
                    arr = np.asarray(latencies)
                    lat = f"{np.median(arr) * 1e3:.2f} ms (p99 {np.quantile(arr, 0.99) * 1e3:.2f})"
                else:
                    lat = "-"
                state = "glove away: holding pose" if away else "live"
                status(
                    f"{rate} | latency {lat} | dropped {st.dropped} | CRC {st.crc_errors} | "
                    f"reconnects {st.reconnects} | {state}"
                )
    except KeyboardInterrupt:
        pass
    finally:
        if viewer is not None:
            viewer.close()
        reader.close()
        gc.unfreeze()
        summary.final_ctrl = data.ctrl.copy()
        summary.final_qpos = data.qpos.copy()
        summary.seconds = time.monotonic() - start if "start" in locals() else 0.0
        summary.reader = reader.stats.as_dict()
    return summary


def stderr_status(line: str) -> None:
    end = "\r" if sys.stderr.isatty() else "\n"
    print(line, end=end, file=sys.stderr, flush=True)
