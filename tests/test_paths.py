"""Where the model and the scenarios are found: the packaged copies when the package holds them,
the checkout's otherwise; packaged scenarios by name; the shared folder's override."""

from __future__ import annotations

from pathlib import Path

import pytest

import glovesim.paths as paths
from glovesim.errors import ScenarioError


def test_the_folders_exist_and_hold_the_model_and_the_scenarios() -> None:
    assert (paths.MJCF_DIR / "hand.xml").is_file() and (paths.MJCF_DIR / "scene.xml").is_file()
    assert (paths.SCENARIOS_DIR / "power.toml").is_file()
    assert (paths.SCENARIOS_DIR / "paper" / "power.toml").is_file()


def test_a_packaged_copy_wins_over_the_checkout(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "mjcf").mkdir()
    monkeypatch.setattr(paths, "files", lambda package: tmp_path)
    assert paths._asset_dir("mjcf") == tmp_path.resolve() / "mjcf"
    # No copy in the package (a source checkout, an editable install): the repository's.
    assert paths._asset_dir("scenarios") == paths.PROJECT_ROOT / "scenarios"


def test_names_top_folder_first() -> None:
    names = paths.packaged_scenario_names()
    assert names[:5] == ["extension", "lateral", "power", "precision", "tripod"]
    assert names[5:] == [f"paper/{n}" for n in names[:5]]


def test_a_name_finds_its_file_or_folder() -> None:
    assert paths.packaged_scenario("power") == paths.SCENARIOS_DIR / "power.toml"
    assert paths.packaged_scenario("paper/tripod") == paths.SCENARIOS_DIR / "paper" / "tripod.toml"
    assert paths.packaged_scenario("paper") == paths.SCENARIOS_DIR / "paper"


@pytest.mark.parametrize(
    "name", ["powr", "power.toml", "../scenarios/power", "/etc/passwd", "paper/", "", "Power"]
)
def test_anything_else_is_not_a_name(name: str) -> None:
    with pytest.raises(ScenarioError, match="nor a packaged scenario .known: extension, lateral"):
        paths.packaged_scenario(name)


def test_shared_dir_follows_its_override(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("GLOVESIM_SHARED", str(tmp_path))
    assert paths.shared_dir() == tmp_path
    monkeypatch.setenv("GLOVESIM_SHARED", str(tmp_path / "absent"))
    assert paths.shared_dir() is None
