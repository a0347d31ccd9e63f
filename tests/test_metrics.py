"""What an episode measures and how it is judged: every failed criterion is named, and a
result with NaN metrics still makes valid JSON."""

from __future__ import annotations

import json
import math

from glovesim.sim.metrics import Metrics, RunResult, judge
from glovesim.sim.scenario import SuccessSection


def test_judge_names_every_failed_criterion() -> None:
    criteria = SuccessSection()
    assert judge(criteria, contacts=3, lift_m=0.1, slip_mm=1.0, max_penetration_mm=0.5) == ""
    reason = judge(criteria, contacts=0, lift_m=0.01, slip_mm=20.0, max_penetration_mm=3.0)
    parts = reason.split("; ")
    assert len(parts) == 4
    assert parts[0] == "the object is not touching the hand"
    assert parts[1] == "lifted 1.0 cm < 8.0 cm"
    assert parts[2] == "slipped 20.0 mm > 10.0 mm"
    assert parts[3] == "penetration 3.00 mm > 2.00 mm"
    # The limits themselves pass.
    at_limits = judge(criteria, contacts=1, lift_m=0.08, slip_mm=10.0, max_penetration_mm=2.0)
    assert at_limits == ""


def test_the_lift_start_is_marked_once_given() -> None:
    metrics = Metrics()
    assert metrics.lift_start_pos is None and metrics.max_penetration_m == 0.0
    metrics.mark_lift_start(([0.0, 0.0, 0.8], [0.01, 0.0, 0.0]))
    assert metrics.lift_start_pos == [0.0, 0.0, 0.8]


def test_a_failed_result_is_valid_json() -> None:
    result = RunResult(
        scenario="x", path=None, grasp="power", source="s", method=None, success=False,
        reason="unstable", lift_m=math.nan, slip_mm=math.nan, max_penetration_mm=0.5,
        contacts=0, sim_time_s=1.0, wall_time_s=0.0, steps=100,
    )  # fmt: skip
    payload = json.loads(json.dumps(result.to_dict()))
    assert payload["lift_m"] is None and payload["slip_mm"] is None
    assert payload["realtime_factor"] is None  # infinite: no wall time
    assert payload["max_penetration_mm"] == 0.5
