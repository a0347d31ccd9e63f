"""One base error for everything a user can get wrong; subclasses say what was wrong and where.

The command line turns any GlovesimError into a one-line message and exit status 2."""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "ActionError",
    "CalibrationError",
    "DataFormatError",
    "GloveError",
    "GlovePortError",
    "GloveTimeoutError",
    "GlovesimError",
    "InputLimitError",
    "OutputError",
    "RenderError",
    "ScenarioError",
    "SimulationError",
]


class GlovesimError(Exception):
    """Base class of every error caused by input, files or devices rather than by a bug."""


class DataFormatError(GlovesimError):
    """A data file (CSV, JSON, TOML) does not follow its format.

    `row` counts lines of the file as an editor shows them (the header is row 1)."""

    def __init__(
        self,
        path: str | Path | None,
        message: str,
        *,
        row: int | None = None,
        column: str | None = None,
    ) -> None:
        self.path = None if path is None else str(path)
        self.row = row
        self.column = column
        self.detail = message
        where = self.path or "<input>"
        if row is not None:
            where += f", row {row}"
        if column is not None:
            where += f", column '{column}'"
        super().__init__(f"{where}: {message}")


class OutputError(GlovesimError):
    """An output cannot be written where it was asked for: it is an input, a directory, a
    block device, a foreign file, or its folder refuses it (docs/files.md)."""


class InputLimitError(GlovesimError):
    """A number, count, time span or file size beyond what glovesim accepts (glovesim.limits)."""


class CalibrationError(GlovesimError):
    """Calibration data cannot produce a calibration, or a calibration file is unusable."""


class ScenarioError(GlovesimError):
    """A scenario file is malformed or names something that does not exist."""


class SimulationError(GlovesimError):
    """The simulation became unstable (NaN, MuJoCo warnings) or cannot be built."""


class RenderError(SimulationError):
    """Offscreen rendering failed: no usable GL backend (MUJOCO_GL), or bad render arguments."""


class ActionError(GlovesimError, ValueError):
    """An action given to the gymnasium environment is malformed: wrong shape, NaN or inf."""


class GloveError(GlovesimError):
    """Anything wrong with a physical or emulated glove link."""


class GlovePortError(GloveError):
    """A serial port is wrong, busy, or vanished."""


class GloveTimeoutError(GloveError):
    """The glove stopped talking."""
