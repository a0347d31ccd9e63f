"""What an episode measures, how a grasp is judged, and the record of a run.

`Metrics` holds what an Episode (glovesim.sim.episode) keeps while it runs (its `_measure`,
after every tick); `judge` alone decides success from the finished episode's numbers;
`RunResult` (with its `to_dict`, what `glovesim run --json` prints) and `RunLog` (states at a
video frame rate) are the record. A new metric: a field of `Metrics` updated in
Episode._measure, or a value read at the end in Episode.result, and a field of RunResult.

Metrics: success; lift of the object; its slip and turn relative to the palm from the release
to the end of the hold; the deepest hand-object contact (from contact dist); hand-object
contacts at the end; the digits touching, their normal forces, the force over the object's
weight, the fraction of the hold with the grasp's required contacts, the disturbance test's
displacement, the Ferrari-Canny epsilon (glovesim.sim.contacts); simulated and wall time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from glovesim.sim.contacts import DIGITS, ferrari_canny, missing_contacts

if TYPE_CHECKING:
    from glovesim.sim.episode import Episode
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
    # The grasp (glovesim.sim.contacts): digits touching the object at the end of the hold;
    # the fraction of the hold's ticks with all the grasp's required contacts; the median
    # normal force per digit during the hold, their sum, and the sum over the object's weight;
    # the object's turn in the palm from the release to the end of the hold; how far the
    # disturbance test moved it in the palm (NaN without the test); the Ferrari-Canny epsilon
    # of the contacts at the end of the hold; how far the arm corrected the reach on touch
    # (glovesim.sim.reach); whether the grasp was tried again (glovesim.sim.retry).
    fingers_in_contact: tuple[str, ...] = ()
    contact_fraction: float = 0.0
    normal_force_n: dict[str, float] = field(default_factory=dict)
    total_normal_force_n: float = 0.0
    force_per_weight: float = math.nan
    rotation_deg: float = math.nan
    disturbance_mm: float = math.nan
    epsilon: float = 0.0
    reach_correction_mm: float = 0.0
    retried: bool = False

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
            "fingers_in_contact": " ".join(self.fingers_in_contact),
            "contact_fraction": num(self.contact_fraction, 3),
            **{f"force_{digit}_n": num(self.normal_force_n.get(digit, 0.0), 3) for digit in DIGITS},
            "total_normal_force_n": num(self.total_normal_force_n, 3),
            "force_per_weight": num(self.force_per_weight, 2),
            "rotation_deg": num(self.rotation_deg, 2),
            "disturbance_mm": num(self.disturbance_mm, 2),
            "epsilon": num(self.epsilon, 4),
            "reach_correction_mm": num(self.reach_correction_mm, 2),
            "retried": self.retried,
        }


@dataclass
class Metrics:
    """What an episode measures while it runs (Episode._measure, every tick)."""

    max_penetration_m: float = 0.0
    lift_start_pos: np.ndarray | None = None  # the object's centre when the lift began (world)
    lift_start_rel: np.ndarray | None = None  # ... and in the palm's frame
    release_rel: np.ndarray | None = None  # the object in the palm's frame at the release
    release_quat: np.ndarray | None = None  # ... and its orientation there
    hold_ticks: int = 0
    hold_complete: int = 0  # hold ticks with every contact the grasp requires
    hold_forces: list[list[float]] = field(default_factory=list)  # per tick, DIGITS order
    end_of_hold: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # world, palm, quat
    end_parts: tuple[str, ...] = ()  # the touching parts at the end of the hold
    epsilon: float = 0.0
    disturbance_m: float = math.nan

    def mark_lift_start(self, state: tuple[np.ndarray, np.ndarray]) -> None:
        self.lift_start_pos, self.lift_start_rel = state

    def mark_end_of_hold(self, episode: Episode) -> None:
        if self.end_of_hold is not None:
            return
        pos, rel = episode.object_state()
        self.end_of_hold = (pos, rel, episode.object_quat())
        snapshot = episode.read_contacts(geometry=True)
        self.end_parts = tuple(sorted(snapshot.parts))
        assert episode.contact_reader is not None
        self.epsilon = ferrari_canny(
            snapshot.points,
            snapshot.normals,
            episode.data.xipos[episode.object],
            episode.contact_reader.friction,
            episode.object_length,
        )
        self.disturbance_m = 0.0


def judge(
    criteria: SuccessSection,
    *,
    contacts: int,
    lift_m: float,
    slip_mm: float,
    max_penetration_mm: float,
    grasp: str | None = None,
    contact_fraction: float = 1.0,
    end_parts: Sequence[str] = (),
    rotation_deg: float = 0.0,
    disturbance_mm: float = math.nan,
) -> str:
    """Every failed criterion of a finished grasp, "; "-joined ("" when it succeeded). grasp:
    judge its required contacts (glovesim.sim.contacts.GRASP_REQUIREMENTS) too."""
    problems = []
    if contacts == 0:
        problems.append("the object is not touching the hand")
    if grasp is not None and contact_fraction < criteria.min_contact_fraction:
        missing = missing_contacts(grasp, end_parts)
        problems.append(
            f"the grasp's contacts in {contact_fraction:.0%} of the hold "
            f"< {criteria.min_contact_fraction:.0%}"
            + (f" (missing at its end: {', '.join(missing)})" if missing else "")
        )
    if rotation_deg > criteria.max_rotation_deg:
        problems.append(f"turned {rotation_deg:.0f} deg > {criteria.max_rotation_deg:.0f} deg")
    if disturbance_mm > criteria.max_disturbance_mm:
        problems.append(
            f"the disturbance moved it {disturbance_mm:.0f} mm > "
            f"{criteria.max_disturbance_mm:.0f} mm"
        )
    if lift_m < criteria.min_lift_m:
        problems.append(f"lifted {lift_m * 100:.1f} cm < {criteria.min_lift_m * 100:.1f} cm")
    if slip_mm > criteria.max_slip_mm:
        problems.append(f"slipped {slip_mm:.1f} mm > {criteria.max_slip_mm:.1f} mm")
    if max_penetration_mm > criteria.max_penetration_mm:
        problems.append(
            f"penetration {max_penetration_mm:.2f} mm > {criteria.max_penetration_mm:.2f} mm"
        )
    return "; ".join(problems)
