"""Pre-cooling advice: crossing, lead time, the cooling power that holds the limit, and a
recommendation with hysteresis that does not flap."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from packtherm.models.forecast.precool import (
    PrecoolAdvisor,
    PrecoolSettings,
    PrecoolSettingsError,
    assess,
)

C_PACK = 160 * 20 * 693.24  # J/K, the bus pack's lumped thermal mass


def ramp(start_c: float, rate_k_per_s: float, n: int = 120) -> np.ndarray:
    return start_c + rate_k_per_s * np.arange(1, n + 1)


def test_crossing_peak_and_the_power_that_holds_the_limit():
    temps = ramp(34.0, 0.02)  # reaches 35 at t = 50 s, 36.4 at 120 s
    peak, peak_in, crossing, power = assess(temps, 35.0, C_PACK)
    assert (peak, peak_in, crossing) == (pytest.approx(36.4), 120, 50)
    assert power == pytest.approx(C_PACK * (36.4 - 35.0) / 120)
    # applying that extra power from now lowers T(t) by P t / C: the forecast then stays at
    # or below the limit everywhere, and touches it (the power is no larger than needed)
    cooled = temps - power * np.arange(1, 121) / C_PACK
    assert cooled.max() == pytest.approx(35.0, abs=1e-9)


def test_no_crossing_needs_no_power():
    peak, _, crossing, power = assess(ramp(25.0, 0.001), 35.0, C_PACK)
    assert crossing is None and power == 0.0 and peak < 35.0


def test_recommendation_has_hysteresis_and_holds():
    adv = PrecoolAdvisor(
        PrecoolSettings(limit_c=35.0, hysteresis_k=0.5, min_on_s=60, min_off_s=30), C_PACK
    )
    hot, warm, cool = ramp(34.9, 0.01), np.full(120, 34.7), np.full(120, 33.0)
    a = adv.update(hot, 0.0)
    assert a.recommend and a.changed and a.crossing_in_s == 10
    assert adv.update(warm, 1.0).recommend  # within the hysteresis band: stays on
    assert adv.update(cool, 30.0).recommend  # below the band but on for < 60 s: held
    off = adv.update(cool, 61.0)
    assert not off.recommend and off.changed
    assert not adv.update(hot, 70.0).recommend  # off for < 30 s: held off
    assert adv.update(hot, 92.0).recommend
    assert adv.switches == 3


def test_a_forecast_wobbling_around_the_limit_does_not_flap():
    adv = PrecoolAdvisor(PrecoolSettings(), C_PACK)
    rng = np.random.default_rng(1)
    states = [
        adv.update(np.full(120, 35.0 + rng.normal(0, 0.15)), float(k)).recommend for k in range(600)
    ]
    assert sum(a != b for a, b in itertools.pairwise(states)) <= 2


def test_state_round_trip_and_bad_settings():
    adv = PrecoolAdvisor(PrecoolSettings(), C_PACK)
    adv.update(ramp(35.0, 0.01), 5.0)
    other = PrecoolAdvisor(PrecoolSettings(), C_PACK)
    other.restore(adv.to_dict())
    assert (other.recommend, other.since_s, other.switches) == (True, 5.0, 1)
    with pytest.raises(PrecoolSettingsError, match=r"hysteresis_k: .*-1"):
        PrecoolSettings(hysteresis_k=-1)


def test_a_pack_already_above_the_limit_gets_the_power_that_stops_the_rise():
    """Not the power that would undo the excess within the first second."""
    temps = ramp(35.1, 0.01)  # 0.1 K above now, still rising 0.01 K/s
    _, _, crossing, power = assess(temps, 35.0, C_PACK, start_c=35.1)
    assert crossing == 1
    assert power == pytest.approx(C_PACK * 0.01)  # 0.01 K/s held at zero
    cooled = temps - power * np.arange(1, 121) / C_PACK
    assert cooled.max() == pytest.approx(35.1, abs=1e-9)
    # below the limit now, the start changes nothing: the limit is the ceiling
    below = ramp(34.0, 0.02)
    assert assess(below, 35.0, C_PACK, start_c=34.0)[3] == assess(below, 35.0, C_PACK)[3]


def test_the_advice_is_made_on_the_forecast_plus_k_sigma_of_the_estimate():
    """A forecast peaking 0.1 K below the limit from an estimate of 0.08 K sigma: taken at
    its word it needs no cooling; with the default 2 sigma it reaches the limit, the
    crossing and the power are those of the raised forecast, and the peak reported is the
    forecast's own. An unknown sigma adds nothing; a sure estimate changes nothing."""
    temps = ramp(34.5, 0.4 / 120)  # peak 34.9 at 120 s
    plain = PrecoolAdvisor(PrecoolSettings(), C_PACK).update(temps, 0.0, 34.5)
    assert not plain.recommend and plain.margin_k == 0.0
    adv = PrecoolAdvisor(PrecoolSettings(), C_PACK).update(temps, 0.0, 34.5, sigma_k=0.08)
    assert adv.recommend and adv.margin_k == pytest.approx(0.16)
    raised = temps + 0.16
    _, _, crossing, power = assess(raised, 35.0, C_PACK, 34.66)
    assert adv.crossing_in_s == crossing and adv.required_power_w == pytest.approx(power)
    assert adv.peak_c == pytest.approx(34.9) and "2 sigma" in adv.reason
    assert adv.to_dict()["margin_k"] == pytest.approx(0.16)
    for sigma in (float("nan"), 0.0):
        a = PrecoolAdvisor(PrecoolSettings(), C_PACK).update(temps, 0.0, 34.5, sigma_k=sigma)
        assert not a.recommend and a.margin_k == 0.0
    off = PrecoolAdvisor(PrecoolSettings(sigma_margin=0.0), C_PACK)
    assert not off.update(temps, 0.0, 34.5, sigma_k=0.08).recommend
    with pytest.raises(PrecoolSettingsError, match="sigma_margin"):
        PrecoolSettings(sigma_margin=-1.0)
