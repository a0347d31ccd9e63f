"""Scripted policies for the grasp environment: the glove-driven one (glove source ->
calibrated estimator -> action, the loop `glovesim run` runs for a glove scenario) and the
reference one (the subject's true angles).

    import gymnasium as gym
    import glovesim.envs
    from glovesim.envs.policies import GlovePolicy

    env = gym.make("glovesim/TripodGrasp-v0")
    policy = GlovePolicy(env, method="synergy")
    obs, info = env.reset(seed=0)
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        if terminated or truncated:
            break

A policy follows the environment's episode: at each call it takes the glove frame due at the
coming step, its estimate, and the scenario's squeeze as the engine ramps it in
(glovesim.sim.episode.Episode.scripted_targets), so with one control tick per step and
action_type="degrees" the episode is `glovesim run`'s, to the last bit.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from glovesim.joints import JOINT_NAMES
from glovesim.sources import calibrate_for_source, frame_angles

__all__ = ["GlovePolicy", "ReferencePolicy"]


def _grasp_env(env: Any) -> Any:
    from glovesim.envs.grasp import GraspEnv

    inner = getattr(env, "unwrapped", env)
    if not isinstance(inner, GraspEnv):
        raise TypeError(f"a glovesim grasp environment is needed, got {type(inner).__name__}")
    return inner


class ReferencePolicy:
    """The subject's reference posture (the true angles of the closing trial) plus the
    scenario's squeeze: what `glovesim run` feeds a reference scenario."""

    def __init__(self, env: Any) -> None:
        self.env = _grasp_env(env)

    def __call__(self, observation: Any = None, info: Any = None) -> np.ndarray:
        return self.env.action_from_degrees(self.env.reference_angles())


class GlovePolicy:
    """The episode subject's glove through a calibrated estimator, as actions.

    method: an estimator of glovesim.estimators.ESTIMATORS; default the scenario's
        [estimator].method. calibration: "synthetic" (fitted on the episode's subject wearing
        the synthetic glove, `trials` trials per representative pattern) or a CALIB.json
        path; default the scenario's. streaming: estimate one frame per call (estimate_frame,
        as live teleoperation does) instead of the whole trial once per episode (as
        `glovesim run` does; the two differ in the last bits).

    The glove frames are the environment's (GraspEnv.glove_frames: the scenario's recording,
    or the synthetic glove on the subject's motion); a new subject (subjects=N) is calibrated
    at its first call."""

    def __init__(
        self,
        env: Any,
        *,
        method: str | None = None,
        calibration: str | Path | None = None,
        trials: int | None = None,
        streaming: bool = False,
    ) -> None:
        self.env = _grasp_env(env)
        estimator = self.env.scenario.estimator
        self.method = method or estimator.method
        self.calibration = estimator.calibration if calibration is None else calibration
        self.trials = estimator.trials if trials is None else trials
        self.streaming = streaming
        self._setup: Any = None
        self._estimator: Any = None
        self._targets: np.ndarray | None = None

    @property
    def estimator(self) -> Any:
        """The estimator of the current episode's subject."""
        self._follow()
        return self._estimator

    def __call__(self, observation: Any = None, info: Any = None) -> np.ndarray:
        env = self.env
        self._follow()
        if self.streaming:
            angles = np.zeros(len(JOINT_NAMES))
            estimate = self._estimator.estimate_frame(env.glove_values())
            for k, name in enumerate(estimate.joint_names):
                if name in JOINT_NAMES:
                    angles[JOINT_NAMES.index(name)] = estimate.angles[k]
            return env.action_from_degrees(angles + env.episode.squeeze_offsets())
        return env.action_from_degrees(env.episode.scripted_targets(self._targets))

    def _follow(self) -> None:
        """Calibrate and estimate for the environment's current setup (a new subject)."""
        env = self.env
        if env.setup is self._setup:
            return
        source = env.source
        if source.kind == "reference":
            # The subject's synthetic glove: the very motion the reference replays.
            source = dataclasses.replace(source, kind="synthetic")
        self._estimator = calibrate_for_source(
            source, self.method, self.calibration, trials=self.trials
        )
        self._targets = (
            None if self.streaming else frame_angles(env.glove_frames(), self._estimator)
        )
        self._setup = env.setup
