"""Where the project's model and scenario files live, installed or in a source checkout.

The repository keeps them at its top, in mjcf/ and scenarios/; the wheel maps both into the
package (glovesim/mjcf/, glovesim/scenarios/: pyproject.toml, force-include). importlib.resources
finds the packaged copies; a source checkout or an editable install, whose package folder has
none, falls back to the repository's own. Either way MJCF_DIR and SCENARIOS_DIR are real folders
on disk, as MuJoCo's parser needs (a zipped package is not supported).

A packaged scenario has a name, its path under SCENARIOS_DIR without ".toml": "power",
"paper/power"; a packaged folder of scenarios too: "paper".
"""

from __future__ import annotations

import os
import re
from importlib.resources import files
from pathlib import Path

from glovesim.errors import ScenarioError

__all__ = [
    "MJCF_DIR",
    "PROJECT_ROOT",
    "SCENARIOS_DIR",
    "packaged_scenario",
    "packaged_scenario_names",
    "shared_dir",
]

# The folder holding the glovesim package: the repository's root in a source checkout.
PROJECT_ROOT: Path = Path(__file__).resolve().parent.parent


def _asset_dir(name: str) -> Path:
    packaged = files("glovesim") / name
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged.resolve()
    return PROJECT_ROOT / name


MJCF_DIR: Path = _asset_dir("mjcf")
SCENARIOS_DIR: Path = _asset_dir("scenarios")

# A scenario name: lower-case words separated by "/" (no "..", no absolute path, no suffix).
_NAME = re.compile(r"[a-z0-9_][a-z0-9_-]*(/[a-z0-9_][a-z0-9_-]*)*")


def packaged_scenario_names() -> list[str]:
    """Every packaged scenario's name, top folder first ("extension", ..., "paper/power")."""
    names = [
        path.relative_to(SCENARIOS_DIR).with_suffix("").as_posix()
        for path in SCENARIOS_DIR.rglob("*.toml")
    ]
    return sorted(names, key=lambda name: (name.count("/"), name))


def packaged_scenario(name: str) -> Path:
    """The packaged scenario file ("power", "paper/power") or folder ("paper") of a name."""
    if _NAME.fullmatch(name):
        for candidate in (SCENARIOS_DIR / f"{name}.toml", SCENARIOS_DIR / name):
            if candidate.is_file() or (candidate.is_dir() and any(candidate.glob("*.toml"))):
                return candidate
    known = ", ".join(packaged_scenario_names())
    raise ScenarioError(
        f"{name}: neither a scenario file or folder nor a packaged scenario (known: {known})"
    )


def shared_dir() -> Path | None:
    """The team's shared folder beside a source checkout (docs, real recordings, the Menagerie
    Shadow Hand), or None where absent. GLOVESIM_SHARED overrides the location. Only tests and
    benchmarks look for it; they skip what needs it when it is absent."""
    override = os.environ.get("GLOVESIM_SHARED")
    candidate = Path(override) if override else PROJECT_ROOT.parent / "shared"
    return candidate if candidate.is_dir() else None
