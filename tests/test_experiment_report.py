"""The experiment's report files (glovesim.experiment_report): table.md, table.csv,
heatmap.png, summary.json."""

from __future__ import annotations

import csv
import json

import pytest
from conftest import EXPERIMENT_METHODS as METHODS

from glovesim.experiment import PHASES, PROTOCOLS, run_experiment
from glovesim.scoring import COLUMNS
from glovesim.subjects import ADL_GRASPS


def test_outputs_exist_and_parse(small_experiment) -> None:
    result, paths = small_experiment
    assert set(paths) == {"markdown", "csv", "heatmap", "summary"}
    summary = json.loads(paths["summary"].read_text())
    assert summary["methods"] == list(METHODS)
    assert summary["protocols"] == list(PROTOCOLS)
    assert summary["grasps"] == list(ADL_GRASPS)
    assert summary["subjects"] == ["s01", "s02"]
    assert summary["paper_table_i"]["power"]["ring"] == 12.5
    for method in METHODS:
        for protocol in PROTOCOLS:
            for phase in PHASES:
                cell = summary["results"][method][protocol][phase]
                assert cell["average"] == pytest.approx(
                    result.average(method, protocol, phase), abs=1e-4
                )
                assert 0.5 < cell["average"] < 40.0
                assert set(cell["mean"]) == {*ADL_GRASPS, "average"}
                assert set(cell["per_subject"]) == {"s01", "s02"}

    with open(paths["csv"], newline="") as handle:
        rows = list(csv.DictReader(handle))
    expected = len(METHODS) * len(PROTOCOLS) * len(PHASES) * (len(ADL_GRASPS) + 1)
    assert len(rows) == expected * len(COLUMNS)
    row = next(
        r
        for r in rows
        if (r["method"], r["protocol"], r["phase"], r["grasp"], r["finger"])
        == ("synergy", "per-subject", "held", "average", "average")
    )
    assert float(row["mean"]) == pytest.approx(
        result.average("synergy", "per-subject", "held"), abs=1e-3
    )
    assert row["paper"] == "9.2" and row["subjects"] == "2"

    markdown = paths["markdown"].read_text()
    assert "## synergy, cross-subject, held grasp" in markdown
    assert "The paper's Table I" in markdown and "| power | 7.3 | 12.0 |" in markdown
    assert paths["heatmap"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_deterministic(small_experiment, tmp_path) -> None:
    _, first = small_experiment
    _, second = run_experiment(
        tmp_path, subjects=2, seed=3, trials=2, methods=METHODS, protocol="both", progress=False
    )
    for key in ("markdown", "csv", "summary", "heatmap"):
        assert first[key].read_bytes() == second[key].read_bytes(), key
