"""What an episode measures, and its outcome: the object's motion in the hand, the contacts, the
grasp's judged result (glovesim.sim.metrics.judge) and the RunResult of a run.

`EpisodeMeasures` is the half of glovesim.sim.episode.Episode that reads the state the engine
keeps (the MuJoCo data, the metrics gathered tick by tick) and changes nothing in it but what
`result` restores (the disturbance's gravity, the hand-over's weld), so the engine's module holds
how an episode runs and this one what it says about it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from glovesim.sim.contacts import DIGITS, ContactReader, ContactSnapshot
from glovesim.sim.metrics import Metrics, RunLog, RunResult, judge

if TYPE_CHECKING:
    from glovesim.sim.reach import ReachCorrection
    from glovesim.sim.retry import GraspRetry
    from glovesim.sim.scenario import Scenario
    from glovesim.sim.setup import ScenarioSetup

__all__ = ["EpisodeMeasures"]


class EpisodeMeasures:
    """Measurements and outcome of an Episode (its base class: the attributes below are the
    engine's)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    setup: ScenarioSetup
    scenario: Scenario | None
    metrics: Metrics
    contact_reader: ContactReader | None
    reach: ReachCorrection | None
    retry: GraspRetry | None
    object: int
    hand_root: int
    hand_geom: np.ndarray
    object_geom: np.ndarray
    hand_bodies: np.ndarray
    object_weight_n: float
    gravity: np.ndarray
    hold_eq: int
    hold_solref: np.ndarray | None
    failure: str
    steps: int
    ticks: int
    substeps: int
    dt: float
    _touch_slot: np.ndarray
    _log: dict[str, list[Any]]
    _log_every: int
    _wall_start: float

    # The engine's (glovesim.sim.episode.Episode): a property and a method.
    phase_times: dict[str, float]
    read_contacts: Callable[..., ContactSnapshot]

    def _pair_mask(self) -> np.ndarray:
        ncon = self.data.ncon
        geoms = self.data.contact.geom[:ncon]
        hand, obj = self.hand_geom, self.object_geom
        return (hand[geoms[:, 0]] & obj[geoms[:, 1]]) | (hand[geoms[:, 1]] & obj[geoms[:, 0]])

    def _deepest(self) -> float:
        """Deepest hand-object penetration now (m, >= 0)."""
        if not self.data.ncon:
            return 0.0
        pair = self._pair_mask()
        if not pair.any():
            return 0.0
        return max(0.0, -float(self.data.contact.dist[: self.data.ncon][pair].min()))

    def contacts(self) -> int:
        """How many contacts join the hand and the object now."""
        if not self.data.ncon:
            return 0
        return int(self._pair_mask().sum())

    def touch_forces(self) -> np.ndarray:
        """The object's normal contact force on each hand body now (N, `hand_bodies` order)."""
        forces = np.zeros(len(self.hand_bodies))
        if not self.data.ncon:
            return forces
        wrench = np.zeros(6)
        geoms = self.data.contact.geom
        for index in np.flatnonzero(self._pair_mask()):
            mujoco.mj_contactForce(self.model, self.data, int(index), wrench)
            g1, g2 = geoms[index]
            hand = g1 if self.hand_geom[g1] else g2
            forces[self._touch_slot[self.model.geom_bodyid[hand]]] += abs(wrench[0])
        return forces

    def object_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's centre in the world, and in the palm's frame."""
        data = self.data
        pos = data.xpos[self.object].copy()
        palm = data.xmat[self.hand_root].reshape(3, 3)
        rel = palm.T @ (pos - data.xpos[self.hand_root])
        return pos, rel

    def object_quat(self) -> np.ndarray:
        """The object's orientation in the palm's frame (w, x, y, z)."""
        inverse = np.zeros(4)
        mujoco.mju_negQuat(inverse, self.data.xquat[self.hand_root])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, inverse, self.data.xquat[self.object])
        return quat

    def lift_m(self) -> float:
        """How far the object rose since the lift began (NaN before)."""
        start = self.metrics.lift_start_pos
        if start is None:
            return math.nan
        return float(self.data.xpos[self.object][2] - start[2])

    def slip_mm(self) -> float:
        """How far the object moved in the palm's frame since the lift began (NaN before)."""
        start = self.metrics.lift_start_rel
        if start is None:
            return math.nan
        return float(np.linalg.norm(self.object_state()[1] - start) * 1000.0)

    @property
    def max_penetration_mm(self) -> float:
        return self.metrics.max_penetration_m * 1000.0

    def log(self) -> RunLog | None:
        """The states logged so far (None when nothing was)."""
        log = self._log
        if not log["qpos"]:
            return None
        return RunLog(
            fps=1.0 / (self._log_every * self.substeps * self.dt) if self._log_every else 0.0,
            time=np.asarray(log["time"]),
            qpos=np.asarray(log["qpos"]),
            mocap_pos=np.asarray(log["mocap_pos"]),
            mocap_quat=np.asarray(log["mocap_quat"]),
            reference_qpos=np.asarray(log["ref"]) if log["ref"] else None,
            phase=list(log["phase"]),
        )

    def grasp_motion(self) -> tuple[float, float, float]:
        """(lift_m, slip_mm, rotation_deg) of the grasp: the object's rise from the start of
        the lift, its travel and turn in the palm from the release (else the lift's start), all
        to the end of the hold (now, without a disturbance test). NaN before the lift."""
        metrics = self.metrics
        if metrics.lift_start_pos is None or metrics.lift_start_rel is None:
            return math.nan, math.nan, math.nan
        if metrics.end_of_hold is not None:
            pos, rel, quat = metrics.end_of_hold
        else:
            (pos, rel), quat = self.object_state(), self.object_quat()
        start = metrics.release_rel if metrics.release_rel is not None else metrics.lift_start_rel
        lift = float(pos[2] - metrics.lift_start_pos[2])
        slip = float(np.linalg.norm(rel - start) * 1000.0)
        rotation = 0.0
        if metrics.release_quat is not None:
            inverse = np.zeros(4)
            mujoco.mju_negQuat(inverse, metrics.release_quat)
            delta = np.zeros(4)
            mujoco.mju_mulQuat(delta, quat, inverse)
            rotation = float(np.degrees(2.0 * np.arccos(min(1.0, abs(float(delta[0]))))))
        return lift, slip, rotation

    @property
    def contact_fraction(self) -> float:
        """The fraction of the hold's ticks with every contact the grasp requires."""
        metrics = self.metrics
        return metrics.hold_complete / metrics.hold_ticks if metrics.hold_ticks else 0.0

    def outcome(self) -> tuple[str, float, float]:
        """(reason, lift_m, slip_mm) now: the failure, or the judged criteria ("" = success)."""
        if self.failure:
            return self.failure, math.nan, math.nan
        if self.metrics.lift_start_pos is None:
            return "the run ended before the lift", math.nan, math.nan
        lift, slip, rotation = self.grasp_motion()
        assert self.scenario is not None
        metrics = self.metrics
        parts = metrics.end_parts if metrics.end_of_hold is not None else self.read_contacts().parts
        reason = judge(
            self.scenario.success,
            contacts=self.contacts(),
            lift_m=lift,
            slip_mm=slip,
            max_penetration_mm=self.max_penetration_mm,
            grasp=self.scenario.grasp if self.contact_reader is not None else None,
            contact_fraction=self.contact_fraction,
            end_parts=tuple(parts),
            rotation_deg=rotation,
            disturbance_mm=metrics.disturbance_m * 1000.0,
        )
        return reason, lift, slip

    def result(self, *, setup_s: float = 0.0) -> RunResult:
        """The episode's RunResult (judged now: call it when done). setup_s: the time spent
        preparing the setup, counted into wall_time_s."""
        reason, lift, slip = self.outcome()
        rotation = self.grasp_motion()[2] if not self.failure else math.nan
        # The disturbance turned gravity, the hand-over softened the weld; the model may be
        # shared with another run.
        self.model.opt.gravity[:] = self.gravity
        if self.hold_solref is not None:
            self.model.eq_solref[self.hold_eq] = self.hold_solref
        metrics = self.metrics
        forces = (
            np.median(np.asarray(metrics.hold_forces), axis=0)
            if metrics.hold_forces
            else np.zeros(len(DIGITS))
        )
        total_force = float(forces.sum())
        parts = metrics.end_parts if metrics.end_of_hold is not None else self.read_contacts().parts
        scenario = self.scenario
        frames = self.setup.frames
        loop_s = time.perf_counter() - self._wall_start
        return RunResult(
            scenario="live" if scenario is None else scenario.name,
            path=None if scenario is None or scenario.path is None else str(scenario.path),
            grasp="" if scenario is None else scenario.grasp,
            source=frames.label,
            method=self.setup.method,
            success=not reason,
            reason=reason or "ok",
            lift_m=lift,
            slip_mm=slip,
            max_penetration_mm=self.max_penetration_mm,
            contacts=self.contacts(),
            sim_time_s=self.steps * self.dt,
            wall_time_s=setup_s + loop_s,
            steps=self.ticks * self.substeps,
            setup_s=setup_s,
            timestep_s=self.dt,
            phase_times=self.phase_times,
            log=self.log(),
            model=self.model,
            fingers_in_contact=tuple(d for d in DIGITS if d in parts),
            contact_fraction=self.contact_fraction,
            normal_force_n=dict(zip(DIGITS, (float(f) for f in forces), strict=True)),
            total_normal_force_n=total_force,
            force_per_weight=(
                total_force / self.object_weight_n if self.object_weight_n > 0 else math.nan
            ),
            rotation_deg=rotation,
            disturbance_mm=metrics.disturbance_m * 1000.0,
            epsilon=metrics.epsilon,
            reach_correction_mm=(
                float(np.linalg.norm(self.reach.shift_m)) * 1000.0 if self.reach else 0.0
            ),
            retried=self.retry is not None and self.retry.started,
        )
