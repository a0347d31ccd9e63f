"""The packaged scenarios, listed: one entry per file, each loaded, in a readable table."""

from __future__ import annotations

from glovesim.paths import SCENARIOS_DIR
from glovesim.sim.catalog import format_catalog, list_scenarios
from glovesim.subjects import ADL_GRASPS


def test_every_packaged_scenario_is_listed_with_its_grasp_and_source() -> None:
    entries = list_scenarios()
    assert len(entries) == len(list(SCENARIOS_DIR.rglob("*.toml"))) == 10
    by_name = {entry.name: entry for entry in entries}
    for grasp in ADL_GRASPS:
        assert by_name[grasp].grasp == grasp and by_name[grasp].source == "reference"
        paper = by_name[f"paper/{grasp}"]
        assert paper.source == "synthetic average, paper estimator"
        assert paper.path == SCENARIOS_DIR / "paper" / f"{grasp}.toml"
        assert paper.description
    assert by_name["power"].to_dict()["path"] == str(SCENARIOS_DIR / "power.toml")


def test_the_table_aligns_its_columns() -> None:
    entries = list_scenarios()
    lines = format_catalog(entries).splitlines()
    assert len(lines) == 2 + len(entries)
    column = lines[0].index("grasp")
    assert all(line[column - 2 : column] == "  " for line in lines[2:])
    assert lines[2].startswith("extension ") and lines[-1].startswith("paper/tripod ")
