"""The evaluation summary: Wilson intervals against known values, groups per grasp x method
in a fixed order whatever the row order, medians, and the three files."""

from __future__ import annotations

import json
import random

import pytest

from glovesim.evaluation_summary import summarize, wilson_interval, write_summary

HEADER = ["scenario", "grasp", "method", "success", "reason", "lift_m", "wall_s", "wrist_dx_mm"]


@pytest.mark.parametrize(
    ("successes", "trials", "low", "high"),
    [
        # Wilson score intervals, 95 % (Newcombe 1998, Table I; Agresti & Coull 1998).
        (0, 10, 0.0, 0.2775),
        (5, 10, 0.2366, 0.7634),
        (8, 10, 0.4902, 0.9433),
        (10, 10, 0.7225, 1.0),
        (81, 263, 0.2553, 0.3662),
    ],
)
def test_wilson_interval_known_values(successes, trials, low, high) -> None:
    got = wilson_interval(successes, trials)
    assert got == pytest.approx((low, high), abs=1e-4)


def test_wilson_interval_edges() -> None:
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def row(grasp: str, method: str, success: bool, lift: str) -> dict[str, str]:
    return {
        "scenario": f"{grasp}_{method or 'ref'}",
        "grasp": grasp,
        "method": method,
        "success": "true" if success else "false",
        "reason": "ok" if success else "dropped",
        "lift_m": lift,
        "wall_s": "0.1",
        "wrist_dx_mm": "1.0",
    }


def test_groups_rates_and_medians_do_not_depend_on_row_order(tmp_path) -> None:
    rows = [
        row("tripod", "paper", True, "0.1"),
        row("tripod", "paper", False, ""),
        row("tripod", "paper", True, "0.09"),
        row("power", "", True, "0.095"),
        row("power", "synergy", False, "0.01"),
    ]
    summary = summarize(HEADER, rows, {"perturb": ""})
    shuffled = rows[:]
    random.Random(3).shuffle(shuffled)
    assert summarize(HEADER, shuffled, {"perturb": ""}) == summary
    groups = [(g["grasp"], g["method"], g["runs"], g["successes"]) for g in summary["groups"]]
    assert groups == [
        ("power", "reference", 1, 1),
        ("power", "synergy", 1, 0),
        ("tripod", "paper", 3, 2),
    ]
    tripod = summary["groups"][2]
    assert tripod["success_rate"] == pytest.approx(2 / 3, abs=1e-6)
    assert tripod["wilson95"] == pytest.approx(list(wilson_interval(2, 3)), abs=1e-6)
    # Medians of the metrics over the runs that have the value; none of the perturbation.
    assert tripod["median"] == {"lift_m": pytest.approx(0.095), "wall_s": 0.1}
    assert (summary["runs"], summary["successes"]) == (5, 3)

    written = write_summary(tmp_path, HEADER, rows, {"perturb": "mass=2"})
    assert json.loads((tmp_path / "summary.json").read_text()) == written
    table = (tmp_path / "summary.md").read_text()
    assert "| tripod | paper | 3 | 2 | 67 % |" in table and "`mass=2`" in table
    assert (tmp_path / "summary.png").read_bytes()[:4] == b"\x89PNG"
