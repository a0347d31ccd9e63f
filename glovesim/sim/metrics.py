"""What an episode measures, how a grasp is judged, and the record of a run.

`Metrics` holds what an Episode (glovesim.sim.episode) keeps while it runs (its `_measure`,
after every tick); `judge` alone decides success from the finished episode's numbers;
`RunResult` (with its `to_dict`, what `glovesim run --json` prints) and `RunLog` (states at a
video frame rate) are the record. A new metric: a field of `Metrics` updated in
Episode._measure, or a value read at the end in Episode.result, and a field of RunResult.

Metrics: success; lift of the object; its slip relative to the palm from the start of the lift
to the end; the deepest hand-object contact (from contact dist); hand-object contacts at the
end; simulated and wall time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

if TYPE_CHECKING:
    from glovesim.sim.scenario import SuccessSection

__all__ = ["Metrics", "RunLog", "RunResult", "judge"]


@dataclass
class RunLog:
    """States at a video frame rate, for pictures and videos (glovesim.sim.render).

    qpos: (T, nq); reference_qpos: (T, nq) with the hand at the reference posture where the
    source has one, else None; mocap_pos / mocap_quat: (T, nmocap, 3|4); phase: per frame."""

    fps: float
    time: np.ndarray
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    reference_qpos: np.ndarray | None
    phase: list[str]


@dataclass
class RunResult:
    scenario: str
    path: str | None
    grasp: str
    source: str
    method: str | None
    success: bool
    reason: str
    lift_m: float
    slip_mm: float
    max_penetration_mm: float
    contacts: int
    sim_time_s: float
    wall_time_s: float
    steps: int
    setup_s: float = 0.0
    timestep_s: float = 0.0
    phase_times: dict[str, float] = field(default_factory=dict)
    log: RunLog | None = None
    model: mujoco.MjModel | None = None

    @property
    def realtime_factor(self) -> float:
        """Simulated time over the whole wall time (setup included)."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    @property
    def loop_realtime_factor(self) -> float:
        """Simulated time over the wall time of the phases alone (setup excluded)."""
        loop = self.wall_time_s - self.setup_s
        return self.sim_time_s / loop if loop > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        def num(value: float, digits: int) -> float | None:
            return round(float(value), digits) if math.isfinite(value) else None

        return {
            "scenario": self.scenario,
            "path": self.path,
            "grasp": self.grasp,
            "source": self.source,
            "method": self.method,
            "success": self.success,
            "reason": self.reason,
            "lift_m": num(self.lift_m, 4),
            "slip_mm": num(self.slip_mm, 2),
            "max_penetration_mm": num(self.max_penetration_mm, 3),
            "contacts": self.contacts,
            "sim_time_s": num(self.sim_time_s, 3),
            "wall_time_s": num(self.wall_time_s, 3),
            "realtime_factor": num(self.realtime_factor, 1),
            "setup_s": num(self.setup_s, 3),
            "loop_realtime_factor": num(self.loop_realtime_factor, 1),
            "steps": self.steps,
            "timestep_s": self.timestep_s,
            "phase_times_s": {k: round(v, 3) for k, v in self.phase_times.items()},
        }


@dataclass
class Metrics:
    """What an episode measures while it runs (Episode._measure, every tick)."""

    max_penetration_m: float = 0.0
    lift_start_pos: np.ndarray | None = None  # the object's centre when the lift began (world)
    lift_start_rel: np.ndarray | None = None  # ... and in the palm's frame

    def mark_lift_start(self, state: tuple[np.ndarray, np.ndarray]) -> None:
        self.lift_start_pos, self.lift_start_rel = state


def judge(
    criteria: SuccessSection,
    *,
    contacts: int,
    lift_m: float,
    slip_mm: float,
    max_penetration_mm: float,
) -> str:
    """Every failed criterion of a finished grasp, "; "-joined ("" when it succeeded)."""
    problems = []
    if contacts == 0:
        problems.append("the object is not touching the hand")
    if lift_m < criteria.min_lift_m:
        problems.append(f"lifted {lift_m * 100:.1f} cm < {criteria.min_lift_m * 100:.1f} cm")
    if slip_mm > criteria.max_slip_mm:
        problems.append(f"slipped {slip_mm:.1f} mm > {criteria.max_slip_mm:.1f} mm")
    if max_penetration_mm > criteria.max_penetration_mm:
        problems.append(
            f"penetration {max_penetration_mm:.2f} mm > {criteria.max_penetration_mm:.2f} mm"
        )
    return "; ".join(problems)
