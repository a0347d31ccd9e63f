"""Pretraining the population prior (glovesim.pretraining, `glovesim pretrain`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from glovesim.cli import main
from glovesim.data import read_recording, write_recording
from glovesim.errors import DataFormatError
from glovesim.estimators import PopulationPrior
from glovesim.estimators.task_correction import TASK_RIDGE_GRID, TASK_WEIGHT_GRID
from glovesim.pretraining import (
    SHIPPED_PRIOR,
    SHIPPED_PRIOR_COMMAND,
    PretrainError,
    PretrainOptions,
    load_prior,
    pool_from_recordings,
    pretrain,
    save_prior,
    shipped_prior,
)
from glovesim.subjects import REPRESENTATIVE_PATTERNS, make_subjects
from glovesim.synth import synthesize

# Small and quick: the fit, not its quality, is under test here.
FAST = PretrainOptions(components=2, mixture_samples=1500, iterations=15)
PATTERNS = (*REPRESENTATIVE_PATTERNS, "power", "lateral")


@pytest.fixture(scope="module")
def pool_recording():
    return synthesize(make_subjects(4, 5), PATTERNS, 2, 5)


@pytest.fixture(scope="module")
def pool(pool_recording):
    return pool_from_recordings([pool_recording], split_subjects=True)


@pytest.fixture(scope="module")
def prior(pool) -> PopulationPrior:
    return pretrain(pool, REPRESENTATIVE_PATTERNS, seed=0, options=FAST)


def test_pool_splits_people_by_trial_prefix(pool) -> None:
    assert [s.name.split(":")[-1] for s in pool] == ["s01", "s02", "s03", "s04"]
    for subject in pool:
        assert set(subject.recording.patterns()) == set(PATTERNS)


def test_prior_fields_and_provenance(prior) -> None:
    assert prior.calibration_patterns == REPRESENTATIVE_PATTERNS
    assert len(prior.joint_names) == 20
    assert prior.weights.shape == (2,) and prior.weights.sum() == pytest.approx(1.0)
    assert prior.pool["subjects"] == 4 and prior.pool["seed"] == 0
    assert 0.0 <= prior.blend <= 1.0 and 0.0 <= prior.personal_weight <= 1.0
    # The blend was chosen by leaving people out: every grid point was scored.
    assert len(prior.pool["blend_scores"]) == 20
    # So were the task-trial settings, each left-out person's trials of power and lateral
    # taking turns as the task trial; the chosen pair is the best scored one.
    task_scores = prior.pool["task_scores"]
    assert len(task_scores) == len(TASK_WEIGHT_GRID) * len(TASK_RIDGE_GRID)
    weight, ridge = prior.options["task_weight"], prior.options["task_ridge"]
    assert task_scores[f"weight {weight:g}, ridge {ridge:g}"] == min(task_scores.values())


def test_pretraining_is_deterministic(pool, prior) -> None:
    again = pretrain(pool, REPRESENTATIVE_PATTERNS, seed=0, options=FAST)
    assert json.dumps(again.to_dict()) == json.dumps(prior.to_dict())
    other = pretrain(pool, REPRESENTATIVE_PATTERNS, seed=1, options=FAST)
    assert not np.array_equal(other.means, prior.means)


def test_file_round_trips_exactly(prior, tmp_path: Path) -> None:
    path = tmp_path / "prior.json"
    save_prior(prior, path)
    loaded = load_prior(path)
    assert json.dumps(loaded.to_dict()) == json.dumps(prior.to_dict())
    payload = json.loads(path.read_text())
    assert payload["format"] == "glovesim-prior" and payload["version"] == 1


def test_a_pool_without_a_calibration_pattern_is_refused(pool) -> None:
    lacking = pool[1].recording
    lacking = lacking.select(lacking.pattern != "tip")
    broken = [pool[0], type(pool[1])(pool[1].name, lacking), *pool[2:]]
    with pytest.raises(PretrainError, match=r"s02.*calibration pattern\(s\) tip"):
        pretrain(broken, REPRESENTATIVE_PATTERNS, options=FAST)


def test_a_pool_of_one_is_refused(pool) -> None:
    with pytest.raises(PretrainError, match="at least 2 people"):
        pretrain(pool[:1], REPRESENTATIVE_PATTERNS, options=FAST)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda p: p.update(format="other"), "not a glovesim prior"),
        (lambda p: p.update(version=99), "version 99"),
        (lambda p: p.update(weights=[0.5, 0.6]), "sum to 1"),
        (lambda p: p.update(joint_names=["index_pip", "wrist", *p["joint_names"][2:]]), "wrist"),
        (lambda p: p["covariances"][0][0].__setitem__(1, 1e6), "not symmetric"),
        (lambda p: p.update(ridge=p["ridge"][:-1]), "'ridge': shape"),
        (lambda p: p.update(blend=2.0), "'blend' must lie"),
        (lambda p: p["options"].pop("feature_limit"), "'options'"),
        (lambda p: p.pop("noise"), "missing 'noise'"),
    ],
)
def test_malformed_priors_are_rejected(prior, tmp_path: Path, edit, message) -> None:
    payload = {"format": "glovesim-prior", "version": 1, **prior.to_dict()}
    edit(payload)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(payload))
    with pytest.raises(DataFormatError, match=message):
        load_prior(path)


def test_nan_and_garbage_are_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text('{"format": "glovesim-prior", "version": 1, "blend": NaN}')
    with pytest.raises(DataFormatError, match="NaN"):
        load_prior(path)
    path.write_text("\x80not json")
    with pytest.raises(DataFormatError, match="not a JSON prior"):
        load_prior(path)
    with pytest.raises(DataFormatError, match="no such prior"):
        load_prior(tmp_path / "absent.json")


def test_cli_pretrain_calibrate_estimate_round_trip(pool_recording, tmp_path: Path, capsys) -> None:
    pool_csv, prior_json = tmp_path / "pool.csv", tmp_path / "prior.json"
    write_recording(pool_csv, pool_recording)
    args = ["pretrain", str(pool_csv), "--split-subjects", "--components", "2", "-o"]
    assert main([*args, str(prior_json)]) == 0
    assert "pretrained on 4 people" in capsys.readouterr().out
    user = synthesize(make_subjects(9, 5)[8:], PATTERNS, 3, 8)
    cal, test = tmp_path / "cal.csv", tmp_path / "test.csv"
    write_recording(cal, user.select(np.isin(user.pattern, REPRESENTATIVE_PATTERNS)))
    write_recording(test, user.select(user.pattern == "power"))
    calib, estimate = tmp_path / "calib.json", tmp_path / "estimate.csv"
    assert main(["calibrate", str(cal), "--method", "population", "--prior", str(prior_json),
                 "-o", str(calib)]) == 0  # fmt: skip
    assert main(["estimate", str(calib), str(test), "-o", str(estimate)]) == 0
    out = read_recording(estimate)
    assert set(out.angle_names) == set(user.angle_names)
    sd = {name: out.extra[f"sd_{name}"].astype(float) for name in out.angle_names}
    assert all(np.all(v >= 0) and np.all(np.isfinite(v)) for v in sd.values())
    # The guessed joints say so: the thumb's CMC is less certain than the index PIP.
    assert sd["thumb_cmc"].mean() > sd["index_pip"].mean()
    assert main(["score", str(test), str(estimate), "--final", "0.1"]) == 0


def test_cli_pretrain_sense_on_angles_only(pool_recording, tmp_path: Path, capsys) -> None:
    angles_only = pool_recording.select(np.arange(len(pool_recording)))
    angles_only.sensors = None
    path = tmp_path / "angles.csv"
    write_recording(path, angles_only)
    out = tmp_path / "prior.json"
    assert main(["pretrain", str(path), "--split-subjects", "-o", str(out)]) == 2
    assert "missing sensor columns" in capsys.readouterr().err
    args = ["pretrain", str(path), "--split-subjects", "--sense", "--components", "2"]
    assert main([*args, "-o", str(out)]) == 0
    assert load_prior(out).pool["subjects"] == 4


def test_cli_reports_bad_input_with_status_2(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    cal = tmp_path / "cal.csv"
    write_recording(cal, synthesize(make_subjects(1, 0), REPRESENTATIVE_PATTERNS, 2, 0))
    args = ["calibrate", str(cal), "--method", "population", "--prior", str(bad), "-o"]
    assert main([*args, str(tmp_path / "c.json")]) == 2
    assert "not a glovesim prior" in capsys.readouterr().err
    args = ["calibrate", str(cal), "--prior", str(bad), "-o", str(tmp_path / "c.json")]
    assert main(args) == 2
    assert "for --method population" in capsys.readouterr().err


def test_shipped_prior_is_what_its_command_makes(tmp_path: Path) -> None:
    """SHIPPED_PRIOR_COMMAND, re-run: the same numbers as glovesim/priors/synthetic.json."""
    assert SHIPPED_PRIOR.is_file()
    synth, pretrain_command = SHIPPED_PRIOR_COMMAND.split(" && ")
    pool_csv = tmp_path / "pool.csv"
    synth_args = synth.split()[1:]
    synth_args[synth_args.index("pool.csv")] = str(pool_csv)
    assert main(synth_args) == 0
    out = tmp_path / "synthetic.json"
    pretrain_args = pretrain_command.split()[1:]
    pretrain_args[pretrain_args.index("pool.csv")] = str(pool_csv)
    pretrain_args[-1] = str(out)
    assert main(pretrain_args) == 0
    made, shipped = load_prior(out), shipped_prior()
    scored = ("blend_scores", "task_scores")
    assert {k: v for k, v in made.pool.items() if k not in scored} == {
        k: v for k, v in shipped.pool.items() if k not in scored
    }
    for key in scored:
        assert made.pool[key] == pytest.approx(shipped.pool[key], rel=1e-9)
    assert made.options == shipped.options
    assert made.blend == shipped.blend and made.personal_weight == shipped.personal_weight
    for key in ("crosstalk", "ridge", "weights", "means", "covariances", "measurement", "noise"):
        np.testing.assert_allclose(getattr(made, key), getattr(shipped, key), rtol=1e-6, atol=1e-9)
