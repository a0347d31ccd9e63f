"""The bounds on numbers a user gives: finite, in range, integers where counts are meant."""

from __future__ import annotations

import math

import pytest

from glovesim.errors import InputLimitError
from glovesim.limits import (
    MAX_SAMPLES,
    MAX_SEED,
    check_count,
    check_number,
    check_samples,
    check_seed,
)


def test_numbers():
    assert check_number(5, "--rate", low=0, high=10) == 5.0
    for bad in (math.nan, math.inf, -1, 11, "x", None):
        with pytest.raises(InputLimitError, match="--rate"):
            check_number(bad, "--rate", low=0, high=10)
    with pytest.raises(InputLimitError, match=r"\(0, 10\]"):
        check_number(0, "--rate", low=0, high=10, low_open=True)


def test_counts():
    assert check_count(3, "--trials", high=5) == 3
    for bad in (0, 6, 2.5, 1e308, "3", True):
        with pytest.raises(InputLimitError, match="--trials"):
            check_count(bad, "--trials", high=5)


def test_seeds():
    assert check_seed(0) == 0 and check_seed(MAX_SEED) == MAX_SEED
    for bad in (-1, MAX_SEED + 1, 1.5, "1"):
        with pytest.raises(InputLimitError, match="--seed"):
            check_seed(bad)


def test_samples():
    check_samples(MAX_SAMPLES, "x", "fewer")
    with pytest.raises(InputLimitError, match="fewer"):
        check_samples(MAX_SAMPLES + 1, "x", "fewer")
    with pytest.raises(InputLimitError):
        check_samples(math.nan, "x", "fewer")
