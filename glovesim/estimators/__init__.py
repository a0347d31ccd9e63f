"""Estimators by name: the paper's pattern blend and the stronger ones beside it.

`ESTIMATORS` is the one registry; `calibrate --method NAME`, the experiment and the scenarios
look estimators up here."""

from __future__ import annotations

from glovesim.errors import CalibrationError
from glovesim.estimators.base import Estimate, Estimator, FitSettings, SensorRange
from glovesim.estimators.paper import PaperEstimator
from glovesim.estimators.synergy import SynergyEstimator, SynergyMixtureEstimator

__all__ = [
    "ESTIMATORS",
    "Estimate",
    "Estimator",
    "FitSettings",
    "PaperEstimator",
    "SensorRange",
    "SynergyEstimator",
    "SynergyMixtureEstimator",
    "get_estimator",
]

ESTIMATORS: dict[str, type[Estimator]] = {
    PaperEstimator.name: PaperEstimator,
    SynergyEstimator.name: SynergyEstimator,
    SynergyMixtureEstimator.name: SynergyMixtureEstimator,
}


def get_estimator(name: str) -> type[Estimator]:
    try:
        return ESTIMATORS[name]
    except KeyError:
        known = ", ".join(ESTIMATORS)
        raise CalibrationError(f"unknown estimator '{name}' (known: {known})") from None
