"""The paper's experiment end to end (glovesim.experiment, `glovesim experiment`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import EXPERIMENT_METHODS as METHODS
from conftest import write_reference_file

from glovesim.cli import main
from glovesim.experiment import (
    PHASES,
    PROTOCOLS,
    ExperimentError,
    reference_cohort,
    run_cohort,
    run_experiment,
    synthetic_cohort,
)
from glovesim.paths import shared_dir
from glovesim.subjects import ADL_GRASPS


def test_cross_subject_calibrates_on_the_others_only() -> None:
    cohort = synthetic_cohort(3, seed=5, trials=1)
    # Break subject 0's own calibration: per-subject suffers, cross-subject must not notice.
    broken = cohort[0].calibration.select(np.arange(len(cohort[0].calibration)))
    broken.angles = {k: v + 40.0 for k, v in broken.angles.items()}
    cohort[0].calibration = broken
    result = run_cohort(cohort, ["synergy"], PROTOCOLS)
    per = result.cells["synergy"]["per-subject"]["whole"][:, :, -1].mean(axis=1)
    cross = result.cells["synergy"]["cross-subject"]["whole"][:, :, -1].mean(axis=1)
    assert per[0] > 30.0
    assert cross[0] < 20.0
    # The others' cross-subject calibration includes the broken set: they suffer instead.
    assert cross[1] > per[1] + 5.0


def test_cli_runs_and_reports(tmp_path, capsys) -> None:
    out = tmp_path / "report"
    code = main(
        [
            "experiment",
            "--subjects",
            "2",
            "--trials",
            "2",
            "--methods",
            "paper,synergy-mix",
            "--protocol",
            "per-subject",
            "--no-progress",
            "-o",
            str(out),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "synergy-mix  per-subject" in text and "held grasp" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["protocols"] == ["per-subject"]
    assert summary["methods"] == ["paper", "synergy-mix"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--methods", "paper,nonsense"], "unknown method"),
        (["--subjects", "1", "--protocol", "cross-subject"], "at least two subjects"),
        (["--subjects", "0"], "--subjects"),
        (["--reference", "/nonexistent/file.csv", "--calibrate-on", "a"], "no such file"),
    ],
)
def test_cli_user_errors_exit_2(argv, message, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    assert main(["experiment", "--no-progress", "-o", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_reference_recordings_run(tmp_path) -> None:
    files = [tmp_path / "ref_a.csv", tmp_path / "ref_b.csv"]
    for k, path in enumerate(files):
        write_reference_file(path, k)
    result, paths = run_experiment(
        tmp_path / "out",
        reference=files,
        calibrate_on=["cylindrical", "spherical", "tip"],
        methods=METHODS,
        progress=False,
    )
    assert result.grasps == ["power", "precision"]
    assert result.subjects == ["ref_a", "ref_b"]
    assert json.loads(paths["summary"].read_text())["config"]["calibrate_on"] == [
        "cylindrical",
        "spherical",
        "tip",
    ]


def test_synthetic_world_targets() -> None:
    """The stronger estimator beats the paper's on a few synthetic subjects, both protocols."""
    result = run_cohort(synthetic_cohort(4, seed=11, trials=3), METHODS, PROTOCOLS)
    for protocol in PROTOCOLS:
        for phase in PHASES:
            assert result.average("synergy", protocol, phase) < result.average(
                "paper", protocol, phase
            )


def _west_cohort():
    """West & Hogan, Zenodo 10.5281/zenodo.14532969: read in place, never copied."""
    west = shared_dir() / "data" / "west"
    files = sorted(west.glob("west_s*_angles.csv"))
    if not files:
        pytest.skip("no West recordings in ../shared/data/west")
    return reference_cohort(
        files, ["scissors", "ziptie", "screwdriver"], ["harness_tied", "harness_untied"]
    )


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared (the West recordings)")
def test_west_recordings_synergy_beats_paper_per_subject() -> None:
    result = run_cohort(_west_cohort(), METHODS, ["per-subject"])
    for phase in PHASES:
        paper = result.cells["paper"]["per-subject"][phase][:, :, -1].mean(axis=1)
        synergy = result.cells["synergy"]["per-subject"][phase][:, :, -1].mean(axis=1)
        assert np.all(synergy < paper - 2.0), (phase, paper, synergy)


def test_one_subject_runs_the_protocol_that_applies(tmp_path) -> None:
    result, paths = run_experiment(
        tmp_path, subjects=1, trials=2, methods=["synergy"], protocol="both", progress=False
    )
    assert result.protocols == ["per-subject"]
    assert json.loads(paths["summary"].read_text())["protocols"] == ["per-subject"]


def test_population_beside_the_others_with_task_trials() -> None:
    cohort = synthetic_cohort(3, seed=2, trials=2)
    result = run_cohort(
        cohort, ["paper", "population", "cubic"], ["per-subject"], task_trials=1, seed=0
    )
    for method in result.methods:
        for phase in PHASES:
            assert np.all(np.isfinite(result.cells[method]["per-subject"][phase]))
    # One trial per grasp went to the population method; the other is what everyone is scored on.
    split_test = [len(s.test.trials()) for s in cohort]
    assert split_test == [2 * len(ADL_GRASPS)] * 3
    with pytest.raises(ExperimentError, match="no trial left"):
        run_cohort(cohort, ["population"], ["per-subject"], task_trials=2)


def test_population_needs_a_pool_of_others() -> None:
    cohort = synthetic_cohort(2, seed=2, trials=2)
    with pytest.raises(ExperimentError, match="at least 3 subjects"):
        run_cohort(cohort, ["population"], ["per-subject"])


@pytest.mark.skipif(shared_dir() is None, reason="needs ../shared (the West recordings)")
def test_west_population_beats_the_cubic_leave_one_subject_out() -> None:
    """Pretrained on the other three West subjects (sensed), calibrated on the three tools."""
    result = run_cohort(_west_cohort(), ["population", "cubic"], ["per-subject"])
    gains = {}
    for phase in PHASES:
        cells = {
            m: result.cells[m]["per-subject"][phase][:, :, -1].mean(axis=1) for m in result.methods
        }
        gains[phase] = cells["cubic"] - cells["population"]
    # Measured (docs/experiment.md): 1.1 deg whole, 0.5 held on the mean; no subject lost by
    # more than 0.5.
    assert gains["whole"].mean() >= 1.0 and gains["held"].mean() >= 0.4, gains
    assert np.all(gains["whole"] > -0.5) and np.all(gains["held"] > -0.5), gains
