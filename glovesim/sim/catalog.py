"""The packaged scenarios, listed: what `glovesim scenarios` prints.

Each packaged scenario has a name, its path under glovesim.paths.SCENARIOS_DIR without
".toml" ("power", "paper/power"), which `glovesim run NAME`, `load_scenario(NAME)` and
`gym.make("glovesim/Grasp-v0", scenario=NAME)` accept wherever no file of that name exists.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from glovesim.paths import SCENARIOS_DIR, packaged_scenario_names
from glovesim.sim.scenario import Scenario, load_scenario

__all__ = ["ScenarioEntry", "format_catalog", "list_scenarios"]


@dataclass(frozen=True)
class ScenarioEntry:
    """One packaged scenario. source: where its glove signal comes from, in words
    ("reference", "synthetic average, paper estimator", "recording session.csv")."""

    name: str
    grasp: str
    source: str
    description: str
    path: Path

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "path": str(self.path)}


def _source_text(scenario: Scenario) -> str:
    source = scenario.source
    if source.kind == "reference":
        return "reference"
    origin = source.subject if source.kind == "synthetic" else Path(str(source.file)).name
    return f"{source.kind} {origin}, {scenario.estimator.method} estimator"


def list_scenarios() -> list[ScenarioEntry]:
    """Every packaged scenario, by name, each loaded (so a listed scenario is a valid one)."""
    entries = []
    for name in packaged_scenario_names():
        path = SCENARIOS_DIR / f"{name}.toml"
        scenario = load_scenario(path)
        entries.append(
            ScenarioEntry(name, scenario.grasp, _source_text(scenario), scenario.description, path)
        )
    return entries


def format_catalog(entries: Sequence[ScenarioEntry]) -> str:
    """The entries as a fixed-width table, one row per scenario."""
    name_width = max([8, *(len(e.name) for e in entries)])
    grasp_width = max([5, *(len(e.grasp) for e in entries)])
    source_width = max([6, *(len(e.source) for e in entries)])
    lines = [
        f"{'name':<{name_width}}  {'grasp':<{grasp_width}}  {'source':<{source_width}}  description"
    ]
    lines.append("-" * len(lines[0]))
    lines += [
        f"{e.name:<{name_width}}  {e.grasp:<{grasp_width}}  {e.source:<{source_width}}  "
        f"{e.description}"
        for e in entries
    ]
    return "\n".join(lines)
