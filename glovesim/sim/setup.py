"""What a run needs before its first step: the model, where the hand starts, the glove frames
and their joint targets (glovesim.sim.runner.prepare_scenario and prepare_live build it; an
Episode runs it, as many times as it is reset)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from glovesim.sim.perturbation import Perturbation

if TYPE_CHECKING:
    from glovesim.sim.scenario import Scenario
    from glovesim.sources import GloveFrames

__all__ = ["ScenarioSetup"]


@dataclass
class ScenarioSetup:
    """Everything a run needs, before the first step: the model, where things start, and the
    joint targets of every glove frame (degrees, JOINT_NAMES order).

    scenario is None only for a live session of the hand alone (teleop without a scenario)."""

    scenario: Scenario | None
    model: mujoco.MjModel
    frames: GloveFrames
    targets: np.ndarray
    method: str | None
    hand_length_m: float
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    # What prepare_scenario applied (glovesim.sim.perturbation); identity by default.
    perturbation: Perturbation = field(default_factory=Perturbation)
    # The reach: the wrist starts this far (world, m) short of hand_pos and arrives during the
    # last [hand].approach_s of the close (glovesim.sim.runner.place_wrist); None: the
    # scenario's [hand].approach scaled to the hand.
    approach: np.ndarray | None = None
    # The reach ends before the glove starts closing (during the settle: a wrapping hand's
    # palm comes to the object before its fingers close on it) instead of with the close.
    reach_before_close: bool = False

    def __post_init__(self) -> None:
        # What the episodes change on the shared model and put back at every reset: gravity
        # (the disturbance test turns it) and the held object's weld (the hand-over softens
        # it), as the model was built.
        self.gravity = self.model.opt.gravity.copy()
        self.eq_solref = self.model.eq_solref.copy()
