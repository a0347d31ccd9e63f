"""Bounds on every number a user gives: counts, rates, seeds, durations, time spans, sizes.

No value may hang glovesim or exhaust memory: each limit sits far beyond any real use (a DG5
streams at about 100 Hz; a calibration has tens of trials) and below what a 2 GB machine
handles in seconds to minutes. The limits and what they cost are listed in docs/files.md. A
value outside its bound raises InputLimitError naming the option and the allowed range.
"""

from __future__ import annotations

import math

from glovesim.errors import InputLimitError

__all__ = [
    "ANGLE_LIMIT_DEG",
    "MAX_CALIBRATION_BYTES",
    "MAX_COHORT",
    "MAX_DURATION_S",
    "MAX_GLOVE_SIGNAL_S",
    "MAX_LIVE_TRIALS",
    "MAX_POINTS",
    "MAX_RATE_HZ",
    "MAX_SAMPLES",
    "MAX_SCENARIO_BYTES",
    "MAX_SEED",
    "MAX_SUBJECTS",
    "MAX_SUBJECT_NUMBER",
    "MAX_TIMEOUT_S",
    "MAX_TRIALS",
    "MAX_TRIAL_SECONDS",
    "MAX_TRIAL_SPAN_S",
    "SENSOR_WIRE_RANGE",
    "check_count",
    "check_number",
    "check_samples",
    "check_seed",
]

# Seeds feed np.random.SeedSequence, which takes any non-negative integer; 63 bits is plenty.
MAX_SEED = 2**63 - 1
# Synthetic subjects sNN: each is drawn from its own seed, so the number costs nothing; the
# bound keeps names and seeds sane.
MAX_SUBJECT_NUMBER = 1_000_000
MAX_SUBJECTS = 1000  # --subjects of synth
# --subjects of experiment: the cross-subject protocol fits once per subject on all the others,
# a cost that grows with the square of the cohort.
MAX_COHORT = 200
MAX_TRIALS = 1000  # --trials per subject and pattern
MAX_POINTS = 10_000  # --points of normalised time per pattern
# Sample rates (synth --rate, a scenario's rate_hz): ten times a real DG5 at the top.
MAX_RATE_HZ = 2000.0
# Rows a synthesised or sensed recording may have (each row is ~30 floats in memory and a line
# of CSV): 2 M rows is about 0.5 GB in memory and hundreds of MB of CSV.
MAX_SAMPLES = 2_000_000
# One trial of a recording may span at most this much time: sensing a trial resamples it at the
# glove's rate, so its span, not its row count, sets the cost.
MAX_TRIAL_SPAN_S = 3600.0
# A recording driving a scenario: its trial is the closing phase, simulated step by step.
MAX_GLOVE_SIGNAL_S = 600.0
MAX_DURATION_S = 7 * 24 * 3600.0  # record / emulate --duration
MAX_TIMEOUT_S = 3600.0  # --timeout without a frame
MAX_TRIAL_SECONDS = 60.0  # a timed live-calibration trial
MAX_LIVE_TRIALS = 50  # trials per pattern a person performs at the terminal
# Physical ranges. A DG5 reports 0 (straight) .. 1000 (bent) per finger in an unsigned 16-bit
# field; values a glove can put on the wire lie in 0 .. 65535. Joint angles lie within a turn.
SENSOR_WIRE_RANGE = (0.0, 65535.0)
ANGLE_LIMIT_DEG = 360.0
MAX_SCENARIO_BYTES = 1024 * 1024  # a scenario is a page of TOML
# A calibration file is a few hundred kB; anything this large is not one.
MAX_CALIBRATION_BYTES = 64 * 1024 * 1024


def check_number(
    value: float,
    what: str,
    *,
    low: float,
    high: float,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """A finite number within [low, high] ((low, high] with `low_open`), else InputLimitError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputLimitError(f"{what} must be a number, not {repr(value)[:40]}") from None
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        bracket = "(" if low_open else "["
        suffix = f" {unit}" if unit else ""
        raise InputLimitError(
            f"{what} must be a finite number in {bracket}{low:g}, {high:g}]{suffix}, not {value}"
        )
    return number


def check_count(value: int, what: str, *, low: int = 1, high: int) -> int:
    """An integer within [low, high], else InputLimitError."""
    if isinstance(value, bool) or not isinstance(value, int):
        shown = f"{value:g}" if isinstance(value, float) else repr(value)[:40]
        raise InputLimitError(f"{what} must be an integer between {low} and {high}, not {shown}")
    if not low <= value <= high:
        raise InputLimitError(f"{what} must be between {low} and {high}, not {value}")
    return value


def check_seed(value: int, what: str = "--seed") -> int:
    """A seed: an integer 0 .. 2**63-1."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise InputLimitError(f"{what} must be an integer from 0 to 2**63-1, not {value!r}")
    return value


def check_samples(samples: float, what: str, advice: str) -> None:
    """Refuse a recording that would hold more than MAX_SAMPLES rows."""
    if not samples <= MAX_SAMPLES:
        raise InputLimitError(
            f"{what} would hold about {samples:.3g} samples, more than the limit of "
            f"{MAX_SAMPLES:,}; {advice}"
        )
