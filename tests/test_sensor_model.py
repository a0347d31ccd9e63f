"""The synthetic DG5: each effect does what it claims, and turning it off removes it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from glovesim.errors import GlovesimError
from glovesim.glove.sensor_model import (
    EFFECTS,
    DG5SensorModel,
    GloveUnit,
    MissingSensedJointError,
    SensorModelParams,
)
from glovesim.joints import FINGERS, JOINT_NAMES, flexion_joints

IDEAL = SensorModelParams.ideal()


def constant(duration: float = 2.0, rate: float = 100.0, **values: float):
    t = np.arange(int(duration * rate) + 1) / rate
    angles = {j: np.full(len(t), values.get(j, 10.0)) for j in JOINT_NAMES}
    return t, angles


def ramp(rate: float = 100.0):
    t = np.arange(301) / rate
    angles = {j: np.full(len(t), 5.0) for j in JOINT_NAMES}
    for f in FINGERS:
        angles[flexion_joints(f)[1]] = 60.0 * np.clip((t - 0.5) / 1.5, 0.0, 1.0)
    return t, angles


def with_only(*effects: str, **overrides: float) -> SensorModelParams:
    params = IDEAL
    defaults = SensorModelParams()
    for effect in effects:
        params = replace(params, **{k: getattr(defaults, k) for k in EFFECTS[effect]})
    return replace(params, **overrides)


def test_ideal_is_linear_in_the_sensed_joint_only() -> None:
    t, angles = ramp()
    times, values = DG5SensorModel(IDEAL, seed=1).sense(t, angles)
    assert np.array_equal(times, t)
    expected = 1000.0 / 150.0 * np.column_stack([angles[flexion_joints(f)[1]] for f in FINGERS])
    assert np.allclose(values, expected)
    assert IDEAL.active_effects() == ()
    assert set(SensorModelParams().active_effects()) == set(EFFECTS)


def test_noise_on_varies_between_sensings_and_off_is_identical() -> None:
    t, angles = ramp()
    noisy = DG5SensorModel(with_only("noise"), seed=2)
    _, a = noisy.sense(t, angles)
    _, b = noisy.sense(t, angles)
    assert not np.array_equal(a, b)
    assert np.std(a - b) == pytest.approx(np.sqrt(2) * 3.0, rel=0.15)
    quiet = DG5SensorModel(SensorModelParams().without("noise", "drift", "jitter"), seed=2)
    _, c = quiet.sense(t, angles)
    _, d = quiet.sense(t, angles)
    assert np.array_equal(c, d)


def test_quantisation_gives_integers() -> None:
    t, angles = ramp()
    _, on = DG5SensorModel(with_only("quantisation", "noise"), seed=3).sense(t, angles)
    assert np.array_equal(on, np.rint(on))
    _, off = DG5SensorModel(with_only("noise"), seed=3).sense(t, angles)
    assert not np.array_equal(off, np.rint(off))
    assert np.max(np.abs(on - off)) <= 0.5


def test_saturation_keeps_values_within_0_1000() -> None:
    t, angles = constant(**{flexion_joints(f)[1]: 200.0 for f in FINGERS})
    angles["index_pip"][:] = -60.0  # hyperextension: below the zero reading
    _, on = DG5SensorModel(with_only("saturation"), seed=4).sense(t, angles)
    assert on.min() >= 0.0 and on.max() <= 1000.0
    assert np.all(on[:, 1] == 0.0) and np.all(on[:, 0] == 1000.0)
    _, off = DG5SensorModel(IDEAL, seed=4).sense(t, angles)
    assert off.max() > 1000.0 and off.min() < 0.0


def test_lag_delays_the_response_to_a_step() -> None:
    t = np.arange(201) / 100.0
    angles = {j: np.zeros(len(t)) for j in JOINT_NAMES}
    angles["middle_pip"] = np.where(t >= 1.0, 60.0, 0.0)
    _, ideal = DG5SensorModel(IDEAL, seed=5).sense(t, angles)
    _, lagged = DG5SensorModel(with_only("lag", lag_tau_s=0.05), seed=5).sense(t, angles)
    step = int(np.argmax(t >= 1.0))
    final = 400.0
    assert ideal[step, 2] == pytest.approx(final)
    assert lagged[step, 2] < 0.3 * final
    # One time constant after the step: 1 - 1/e of the way.
    k = step + 5
    assert lagged[k, 2] == pytest.approx(final * (1 - np.exp(-6 / 5)), rel=0.02)
    assert lagged[-1, 2] == pytest.approx(final, rel=1e-3)


def test_hysteresis_depends_on_direction() -> None:
    t = np.arange(401) / 100.0
    up = np.clip(t / 2.0, 0, 1) * 60.0
    pip = np.where(t <= 2.0, up, 60.0 - 60.0 * np.clip((t - 2.0) / 2.0, 0, 1))
    angles = {j: np.zeros(len(t)) for j in JOINT_NAMES}
    angles["ring_pip"] = pip
    model = DG5SensorModel(with_only("hysteresis", hysteresis_deg=4.0), seed=6)
    _, values = model.sense(t, angles)
    rising = np.argmin(np.abs(t - 1.0))
    falling = np.argmin(np.abs(t - 3.0))
    assert pip[rising] == pytest.approx(pip[falling])
    # Going up the output lags below, coming down it stays above: a 4 degree band.
    assert values[falling, 3] - values[rising, 3] == pytest.approx(4.0 * 1000 / 150, rel=0.01)
    _, none = DG5SensorModel(IDEAL, seed=6).sense(t, angles)
    assert none[falling, 3] == pytest.approx(none[rising, 3])


def test_drift_changes_the_reading_slowly_under_constant_angles() -> None:
    t, angles = constant(duration=120.0, rate=50.0)
    _, drifting = DG5SensorModel(with_only("drift"), seed=7).sense(t, angles)
    change = drifting - drifting[0]
    assert np.max(np.abs(change)) > 3.0
    # Slow: neighbouring samples differ by a tiny fraction of the total wander.
    assert np.max(np.abs(np.diff(drifting, axis=0))) < 1.5
    _, still = DG5SensorModel(IDEAL, seed=7).sense(t, angles)
    assert np.ptp(still, axis=0).max() == 0.0


def test_crosstalk_lets_the_sensor_feel_mcp_and_dip() -> None:
    t = np.arange(101) / 100.0
    angles = {j: np.zeros(len(t)) for j in JOINT_NAMES}
    angles["index_mcp"] = np.linspace(0.0, 60.0, len(t))  # only the MCP moves
    _, felt = DG5SensorModel(with_only("crosstalk"), seed=8).sense(t, angles)
    assert felt[-1, 1] - felt[0, 1] == pytest.approx(0.12 * 60.0 * 1000 / 150)
    assert np.all(felt[:, [0, 2, 3, 4]] == 0.0)
    _, blind = DG5SensorModel(IDEAL, seed=8).sense(t, angles)
    assert np.all(blind == 0.0)
    angles["index_mcp"][:] = 0.0
    angles["thumb_ip"] = np.linspace(0.0, 50.0, len(t))  # thumb IP next to the thumb strip
    _, felt = DG5SensorModel(with_only("crosstalk"), seed=8).sense(t, angles)
    assert felt[-1, 0] == pytest.approx(0.2 * 50.0 * 1000 / 150)


def test_nonlinearity_bends_the_response() -> None:
    t, angles = ramp()
    _, curved = DG5SensorModel(with_only("nonlinearity"), seed=9).sense(t, angles)
    _, straight = DG5SensorModel(IDEAL, seed=9).sense(t, angles)
    middle = np.argmin(np.abs(angles["index_pip"] - 30.0))
    assert curved[middle, 1] > straight[middle, 1] + 10  # saturating: steeper at first
    assert curved[0, 1] == pytest.approx(straight[0, 1])


def test_gain_and_offset_are_per_glove() -> None:
    t, angles = ramp()
    a = DG5SensorModel.for_glove(10, with_only("gain", "offset"))
    b = DG5SensorModel.for_glove(11, with_only("gain", "offset"))
    assert a.glove != b.glove
    assert DG5SensorModel.for_glove(10, with_only("gain", "offset")).glove == a.glove
    _, va = a.sense(t, angles)
    _, ideal = DG5SensorModel(IDEAL, seed=10).sense(t, angles)
    assert np.allclose(va[0], a.glove.offset + np.array(a.glove.gain) * ideal[0])
    assert np.allclose(va[-1], a.glove.offset + np.array(a.glove.gain) * ideal[-1])
    unit = GloveUnit(gain=(1.0, 2.0, 1.0, 1.0, 1.0), offset=(0.0, 0.0, 5.0, 0.0, 0.0))
    _, vu = DG5SensorModel(with_only("gain", "offset"), seed=0, glove=unit).sense(t, angles)
    assert vu[-1, 1] == pytest.approx(2 * ideal[-1, 1]) and vu[0, 2] == pytest.approx(
        ideal[0, 2] + 5
    )


def test_jittered_clock_resamples_at_about_the_rate() -> None:
    t, angles = ramp()
    times, values = DG5SensorModel(with_only("jitter"), seed=12).sense(t, angles)
    steps = np.diff(times)
    assert times[0] == 0.0 and times[-1] <= t[-1]
    assert steps.mean() == pytest.approx(0.01, rel=0.02)
    assert steps.std() > 0.0005 and steps.min() > 0
    expected = np.interp(times, t, angles["index_pip"]) * 1000 / 150
    assert np.allclose(values[:, 1], expected)
    rate = with_only("jitter", rate_hz=50.0)
    times, _ = DG5SensorModel(rate, seed=12).sense(t, angles)
    assert np.diff(times).mean() == pytest.approx(0.02, rel=0.03)
    same, _ = DG5SensorModel(with_only("jitter"), seed=12).sense(t, angles, resample=False)
    assert np.array_equal(same, t)


def test_default_model_is_realistic_and_seeded() -> None:
    t, angles = ramp()
    times, values = DG5SensorModel(seed=13).sense(t, angles)
    assert values.shape == (len(times), 5)
    assert np.array_equal(values, np.rint(values))
    assert values.min() >= 0 and values.max() <= 1000
    again_t, again = DG5SensorModel(seed=13).sense(t, angles)
    assert np.array_equal(again_t, times) and np.array_equal(again, values)


def test_turning_one_effect_off_keeps_the_glove() -> None:
    full = DG5SensorModel(SensorModelParams(), seed=14)
    no_noise = DG5SensorModel(SensorModelParams().without("noise"), seed=14)
    assert full.glove == no_noise.glove


def test_missing_joints() -> None:
    t, angles = ramp()
    del angles["ring_pip"]
    with pytest.raises(MissingSensedJointError, match="ring_pip"):
        DG5SensorModel(seed=0).sense(t, angles)
    t, angles = ramp()
    del angles["index_mcp"], angles["index_dip"]  # neighbours only: uses what is there
    _, values = DG5SensorModel(with_only("crosstalk"), seed=0).sense(t, angles)
    assert np.allclose(values[:, 1], angles["index_pip"] * 1000 / 150)
    t, angles = ramp()
    angles["thumb_mcp"][4] = np.nan
    with pytest.raises(MissingSensedJointError, match="thumb_mcp"):
        DG5SensorModel(seed=0).sense(t, angles)


def test_bad_parameters() -> None:
    with pytest.raises(GlovesimError, match="noise_sd"):
        SensorModelParams(noise_sd=-1.0)
    with pytest.raises(GlovesimError, match="rate_hz"):
        SensorModelParams(rate_hz=0.0)
    with pytest.raises(GlovesimError, match="unknown sensor effect"):
        SensorModelParams().without("magic")
    t, angles = ramp()
    with pytest.raises(GlovesimError, match="backwards"):
        DG5SensorModel(seed=0).sense(t[::-1], angles)
