"""Scenario files: the shipped five validate; every malformed field gets a ScenarioError that
names the file and the field."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from glovesim.errors import ScenarioError
from glovesim.paths import MJCF_DIR, SCENARIOS_DIR
from glovesim.sim.scenario import load_scenario, parse_scenario, scenario_files
from glovesim.subjects import ADL_GRASPS

POWER = SCENARIOS_DIR / "power.toml"


def _payload() -> dict:
    return tomllib.loads(POWER.read_text(encoding="utf-8"))


def test_the_five_shipped_scenarios_validate() -> None:
    files = scenario_files(SCENARIOS_DIR)
    assert sorted(p.stem for p in files) == sorted(ADL_GRASPS)
    for path in files:
        scenario = load_scenario(path)
        assert scenario.grasp == path.stem
        assert scenario.source.kind == "reference"
        assert scenario.phases.lift_m == pytest.approx(0.10)
        assert scenario.phases.lift_s == pytest.approx(1.0)
        assert scenario.phases.hold_s == pytest.approx(2.0)
        assert scenario.success.max_penetration_mm <= 2.0


def test_defaults_fill_optional_sections() -> None:
    payload = _payload()
    for key in ("phases", "squeeze", "success"):
        del payload[key]
    scenario = parse_scenario(payload, "x.toml")
    assert scenario.phases.hold_s == 2.0
    assert scenario.phases.thumb_lag_s == 0.0  # the thumb follows the glove in time
    assert set(scenario.squeeze.degrees) == {"thumb", "index", "middle", "ring", "little"}
    del payload["physics"]
    scenario = parse_scenario(payload, "x.toml")
    assert scenario.physics.timestep_s is None  # the model's own step
    assert scenario.hand.approach == (0.0, 0.0, 0.0)
    # A synthetic subject's grasp is fitted to the object unless the scenario says "free".
    assert scenario.source.posture == "object"


def test_shipped_scenarios_step_at_5_ms_and_the_book_is_reached_for() -> None:
    for path in [*scenario_files(SCENARIOS_DIR), *scenario_files(SCENARIOS_DIR / "paper")]:
        assert load_scenario(path).physics.timestep_s == pytest.approx(0.005)
    reach = load_scenario(SCENARIOS_DIR / "extension.toml").hand
    paper = load_scenario(SCENARIOS_DIR / "paper" / "extension.toml").hand
    assert reach == paper  # the estimator run reaches exactly as the reference run does
    assert 0.02 < sum(v * v for v in reach.approach) ** 0.5 < 0.05


def _mutate(path: tuple[str, ...], value: object) -> dict:
    payload = copy.deepcopy(_payload())
    node = payload
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return payload


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        (("object", "position"), [0.4, 0.0], r"\[object\]\.position: expected 3 numbers, got 2"),
        (("object", "position"), "here", r"\[object\]\.position: expected 3 numbers"),
        (("object", "name"), "spaceship", r"\[object\]\.name: 'spaceship' is neither"),
        (("object", "support"), "magic", r"\[object\]\.support: 'magic' is not one of"),
        (("object", "colour"), "red", r"\[object\]\.colour: unknown field"),
        (("hand", "offset"), _DELETE, r"\[hand\]\.offset: missing \(required\)"),
        (("hand", "length_mm"), 20, r"\[hand\]\.length_mm: must be at least"),
        (("source", "kind"), "telepathy", r"\[source\]\.kind: 'telepathy' is not one of"),
        (("source", "seed"), 1.5, r"\[source\]\.seed: expected an integer"),
        (("source", "subject"), "bob", r"\[source\]\.subject: 'bob' is neither"),
        (("source", "file"), "x.csv", r"\[source\]\.file: only a 'recording' source"),
        (("source", "posture"), "limp", r"\[source\]\.posture: 'limp' is not one of"),
        (("phases", "lift_s"), 0, r"\[phases\]\.lift_s: must be positive"),
        (("phases", "hold_s"), -1, r"\[phases\]\.hold_s: must be at least 0"),
        (("phases", "thumb_lag_s"), -0.1, r"\[phases\]\.thumb_lag_s: must be at least 0"),
        (("phases", "thumb_lag_s"), 9, r"\[phases\]\.thumb_lag_s: must be at most"),
        (("squeeze", "index"), "a lot", r"\[squeeze\]\.index: expected a number"),
        (("squeeze", "pinky"), 5, r"\[squeeze\]\.pinky: unknown field"),
        (("success", "max_slip_mm"), float("nan"), r"\[success\]\.max_slip_mm: expected a finite"),
        (("grasp",), "juggle", r"grasp: 'juggle' is not one of"),
        (("physics", "timestep_s"), 0.003, r"\[physics\]\.timestep_s: 0.003 s does not divide"),
        (("physics", "timestep_s"), 0.02, r"\[physics\]\.timestep_s: must be at most"),
        (("physics", "substeps"), 4, r"\[physics\]\.substeps: unknown field"),
        (("hand", "approach"), [0.0, 0.3, 0.0], r"\[hand\]\.approach: 0.300 m is longer"),
        (("hand", "approach_s"), -1, r"\[hand\]\.approach_s: must be at least 0"),
        (("grip", "reach_rate_mm_s"), -5, r"\[grip\]\.reach_rate_mm_s: must be at least 0"),
        (("grip", "reach_max_mm"), 80, r"\[grip\]\.reach_max_mm: must be at most"),
        (("grip", "preshape_deg"), 45, r"\[grip\]\.preshape_deg: must be at most"),
        (("grip", "preshape_deg"), -1, r"\[grip\]\.preshape_deg: must be at least 0"),
        (("grip", "touch_stop_deg"), 50, r"\[grip\]\.touch_stop_deg: must be at most"),
        (("grip", "touch_stop_deg"), -1, r"\[grip\]\.touch_stop_deg: must be at least 0"),
        (("grip", "retry_shift_mm"), 41, r"\[grip\]\.retry_shift_mm: must be at most"),
        (("grip", "retry_shift_mm"), "far", r"\[grip\]\.retry_shift_mm: expected a number"),
        (("grip", "retry_retreat_mm"), -1, r"\[grip\]\.retry_retreat_mm: must be at least 0"),
    ],
)
def test_malformed_fields_are_named(path, value, expected) -> None:
    with pytest.raises(ScenarioError, match=r"^bad\.toml: " + expected):
        parse_scenario(_mutate(path, value), "bad.toml")


def test_missing_section_is_named() -> None:
    payload = _payload()
    del payload["source"]
    with pytest.raises(ScenarioError, match=r"bad\.toml: \[source\]: missing section"):
        parse_scenario(payload, "bad.toml")


def test_recording_source_needs_a_file() -> None:
    payload = _mutate(("source", "kind"), "recording")
    with pytest.raises(ScenarioError, match=r"\[source\]\.file: missing"):
        parse_scenario(payload, "bad.toml")


def test_reference_source_with_estimator_section_is_refused() -> None:
    payload = _payload()
    payload["estimator"] = {"method": "paper"}
    with pytest.raises(ScenarioError, match=r"\[estimator\]: a 'reference' source uses no"):
        parse_scenario(payload, "bad.toml")


def test_unknown_estimator_method_is_named() -> None:
    payload = _mutate(("source", "kind"), "synthetic")
    payload["estimator"] = {"method": "crystal_ball"}
    with pytest.raises(ScenarioError, match=r"\[estimator\]\.method: 'crystal_ball'"):
        parse_scenario(payload, "bad.toml")


def test_synthetic_source_with_estimator_validates() -> None:
    payload = _mutate(("source", "kind"), "synthetic")
    payload["estimator"] = {"method": "paper", "calibration": "synthetic", "trials": 6}
    scenario = parse_scenario(payload, "ok.toml")
    assert scenario.estimator.method == "paper"
    assert scenario.estimator.trials == 6


def test_bad_toml_syntax_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[object\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken\.toml: not valid TOML"):
        load_scenario(path)


def test_missing_file_and_empty_folder(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="no \\*.toml scenario files"):
        scenario_files(tmp_path)


def test_paths_in_a_scenario_are_relative_to_its_file(tmp_path: Path) -> None:
    text = POWER.read_text(encoding="utf-8").replace(
        'kind = "reference"', 'kind = "recording"\nfile = "data/session.csv"'
    )
    text += '\n[estimator]\nmethod = "paper"\ncalibration = "calib.json"\n'
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    scenario = load_scenario(path)
    assert scenario.source.file == tmp_path / "data" / "session.csv"
    assert scenario.estimator.calibration == tmp_path / "calib.json"


def _scenario_in(folder: Path, obj: str, extra: str = "") -> Path:
    """The power scenario, written into `folder` with another [object].name (and extra TOML)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = POWER.read_text(encoding="utf-8").replace('name = "can"', f'name = "{obj}"', 1)
    path = folder / "mine.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def test_an_object_outside_the_scenarios_folder_is_refused(tmp_path: Path) -> None:
    can = (MJCF_DIR / "objects" / "can.xml").read_text(encoding="utf-8")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "can.xml").write_text(can, encoding="utf-8")
    for name in ("/etc/passwd", "../elsewhere/can.xml", str(tmp_path / "elsewhere" / "can.xml")):
        path = _scenario_in(tmp_path / "mine", name)
        with pytest.raises(ScenarioError, match=r"mine\.toml: \[object\]\.name: .*outside"):
            load_scenario(path)
    loaded = load_scenario(path, allow_outside=True)
    assert Path(loaded.object.name).resolve() == (tmp_path / "elsewhere" / "can.xml").resolve()
    # Inside the folder, or a packaged model, is fine; so is a symlink that stays inside.
    (tmp_path / "mine" / "can.xml").write_text(can, encoding="utf-8")
    assert load_scenario(_scenario_in(tmp_path / "mine", "can.xml")).object.name.endswith("can.xml")
    packaged = MJCF_DIR / "objects" / "can.xml"
    assert load_scenario(_scenario_in(tmp_path / "mine", str(packaged))).object.name
    (tmp_path / "mine" / "link.xml").symlink_to(tmp_path / "elsewhere" / "can.xml")
    with pytest.raises(ScenarioError, match="outside"):
        load_scenario(_scenario_in(tmp_path / "mine", "link.xml"))


def test_an_object_whose_include_leaves_the_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "obj.xml").write_text('<mujoco><include file="/etc/hostname"/></mujoco>')
    with pytest.raises(ScenarioError, match=r"mine\.toml: \[object\]\.name: obj\.xml <include"):
        load_scenario(_scenario_in(tmp_path / "mine", "obj.xml"))


@pytest.mark.parametrize(
    ("replace", "extra", "field"),
    [
        (('kind = "reference"', 'kind = "recording"\nfile = "../x.csv"'), "", r"\[source\]\.file"),
        (
            ('kind = "reference"', 'kind = "synthetic"'),
            '\n[estimator]\ncalibration = "/etc/calib.json"\n',
            r"\[estimator\]\.calibration",
        ),
    ],
)
def test_a_recording_or_calibration_outside_is_refused(
    tmp_path: Path, replace: tuple[str, str], extra: str, field: str
) -> None:
    text = POWER.read_text(encoding="utf-8").replace(*replace) + extra
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=rf"mine\.toml: {field}: .*outside"):
        load_scenario(path)
    assert load_scenario(path, allow_outside=True)


def test_packaged_scenarios_load_by_name_and_a_local_file_wins(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert load_scenario("power").path == SCENARIOS_DIR / "power.toml"
    assert load_scenario("paper/power").source.kind == "synthetic"
    assert [p.stem for p in scenario_files("paper")] == sorted(ADL_GRASPS)
    with pytest.raises(ScenarioError, match="nor a packaged scenario .known: extension"):
        scenario_files("powr")
    with pytest.raises(ScenarioError, match="nor a packaged scenario"):
        load_scenario("../scenarios/power")
    with pytest.raises(ScenarioError, match=r"scenarios/power\.toml: no such .*glovesim scenarios"):
        scenario_files("scenarios/power.toml")
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "mine.toml").write_text(POWER.read_text(encoding="utf-8"))
    assert scenario_files("paper") == [Path("paper") / "mine.toml"]


def test_without_a_file_paths_are_confined_to_the_working_directory(
    tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    payload = _payload()
    payload["source"] = {"kind": "recording", "file": "session.csv"}
    payload["estimator"] = {"calibration": "calib.json"}
    scenario = parse_scenario(payload, "<dict>")
    assert scenario.source.file == Path("session.csv")
    payload["source"]["file"] = "../session.csv"
    with pytest.raises(ScenarioError, match=r"^<dict>: \[source\]\.file: '\.\./session\.csv'"):
        parse_scenario(payload, "<dict>")
    assert parse_scenario(payload, "<dict>", allow_outside=True).source.file


def test_timestep_problem_is_the_one_check_of_a_physics_step() -> None:
    from glovesim.sim.scenario import timestep_problem

    assert timestep_problem(0.002) is None and timestep_problem(0.005) is None
    assert "does not divide" in timestep_problem(0.003)
    assert "at least" in timestep_problem(0.0001)
    assert "at most" in timestep_problem(0.01)
    assert "finite" in timestep_problem(float("nan"))


def test_the_paper_power_grasp_closes_and_grips_as_the_reference_one() -> None:
    # The estimator run differs from the reference run in its glove source only: same phases
    # (the thumb closing last among them) and the same grip.
    reference = load_scenario(SCENARIOS_DIR / "power.toml")
    paper = load_scenario(SCENARIOS_DIR / "paper" / "power.toml")
    assert paper.phases == reference.phases and paper.grip == reference.grip
    assert reference.phases.thumb_lag_s == pytest.approx(0.5)
