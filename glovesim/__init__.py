"""glovesim: a testbed for cheap data gloves.

glove source -> sensor frames -> calibrated estimator -> joint targets -> MuJoCo hand -> metrics

The names here are the pure, fast-to-import core (no MuJoCo, no pyserial); the simulation lives
in `glovesim.sim`, the glove links in `glovesim.glove`."""

from glovesim.calibration import (
    align_by_normalised_time,
    estimate_recording,
    fit_estimator,
    load_calibration,
    save_calibration,
)
from glovesim.data import Recording, read_recording, write_recording
from glovesim.errors import GlovesimError
from glovesim.estimators import ESTIMATORS, Estimate, Estimator, FitSettings
from glovesim.joints import FINGERS, JOINT_NAMES, SENSOR_COLUMNS
from glovesim.scoring import ErrorTable, score_recordings

__version__ = "0.1.0"

__all__ = [
    "ESTIMATORS",
    "FINGERS",
    "JOINT_NAMES",
    "SENSOR_COLUMNS",
    "ErrorTable",
    "Estimate",
    "Estimator",
    "FitSettings",
    "GlovesimError",
    "Recording",
    "__version__",
    "align_by_normalised_time",
    "estimate_recording",
    "fit_estimator",
    "load_calibration",
    "read_recording",
    "save_calibration",
    "score_recordings",
    "write_recording",
]
