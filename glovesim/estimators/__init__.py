"""Estimators by name: the paper's pattern blend and the stronger ones beside it.

`ESTIMATORS` is the one registry; `calibrate --method NAME`, the experiment and the scenarios
look estimators up here."""

from __future__ import annotations

from glovesim.errors import CalibrationError
from glovesim.estimators.base import Estimate, Estimator, FitSettings, SensorRange
from glovesim.estimators.cubic import CubicEstimator
from glovesim.estimators.paper import PaperEstimator
from glovesim.estimators.population import PopulationEstimator
from glovesim.estimators.prior import PopulationPrior
from glovesim.estimators.synergy import SynergyEstimator, SynergyMixtureEstimator

__all__ = [
    "ESTIMATORS",
    "CubicEstimator",
    "Estimate",
    "Estimator",
    "FitSettings",
    "PaperEstimator",
    "PopulationEstimator",
    "PopulationPrior",
    "SensorRange",
    "SynergyEstimator",
    "SynergyMixtureEstimator",
    "get_estimator",
]

ESTIMATORS: dict[str, type[Estimator]] = {
    PaperEstimator.name: PaperEstimator,
    SynergyEstimator.name: SynergyEstimator,
    SynergyMixtureEstimator.name: SynergyMixtureEstimator,
    PopulationEstimator.name: PopulationEstimator,
    CubicEstimator.name: CubicEstimator,
}


def get_estimator(name: str) -> type[Estimator]:
    try:
        return ESTIMATORS[name]
    except KeyError:
        known = ", ".join(ESTIMATORS)
        raise CalibrationError(f"unknown estimator '{name}' (known: {known})") from None
