"""Where the project's model and scenario files live (the repository's mjcf/ and scenarios/)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["MJCF_DIR", "PROJECT_ROOT", "SCENARIOS_DIR", "shared_dir"]

PROJECT_ROOT: Path = Path(__file__).resolve().parent.parent
MJCF_DIR: Path = PROJECT_ROOT / "mjcf"
SCENARIOS_DIR: Path = PROJECT_ROOT / "scenarios"


def shared_dir() -> Path | None:
    """The team's ../shared folder (docs, real recordings, Menagerie), or None where absent.

    GLOVESIM_SHARED overrides the location."""
    override = os.environ.get("GLOVESIM_SHARED")
    candidate = Path(override) if override else PROJECT_ROOT.parent / "shared"
    return candidate if candidate.is_dir() else None
