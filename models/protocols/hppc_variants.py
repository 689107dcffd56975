"""Named HPPC protocol variants: the protocol of `hppc` and other labs' ways of running it.

A lab that brings its own HPPC data did not run packtherm's protocol: its pulses have
other currents and durations (and charge pulses at a fraction of the discharge current,
as the USABC/FreedomCAR manual's regen pulse), its rests are shorter or longer, it steps
SOC in other increments and at another rate, logs at another rate, and its log often
opens with the rested full cell rather than the end of a charge. `packtherm identify` has
to hold on all of them without being told which; the accuracy bench runs every variant
(`bench/bench_accuracy.py`), each in the lab's own thermal chamber (hA per cell).

Each variant is reproducible: a frozen `HppcProtocol` and a chamber, so the physics
reference generates the same log from the same name (`packtherm reference hppc --protocol
NAME`). `held-out` is kept out of all tuning of the identification: it is run and reported
separately, as the honest check of whether a change generalises; its settings differ from
every other variant's (pulse currents, pulse and rest lengths, SOC levels off the 10 %
grid, step rate, logging rate, chamber).
"""

from __future__ import annotations

from dataclasses import dataclass

from .hppc import HppcProtocol

DEFAULT_VARIANT = "packtherm"


@dataclass(frozen=True)
class HppcVariant:
    """A named protocol with the thermal chamber it is run in."""

    name: str
    protocol: HppcProtocol
    chamber_w_per_k: float  # hA per cell towards the chamber air
    about: str
    held_out: bool = False


VARIANTS: dict[str, HppcVariant] = {
    v.name: v
    for v in (
        HppcVariant(
            "packtherm",
            HppcProtocol(),
            3.0,
            "packtherm's own protocol (models/protocols/hppc.py): logged end of charge, "
            "0.5-3C 10 s pulses with 40 s rests, 10 % steps at 1C, 1 h relaxation, 1 Hz",
        ),
        HppcVariant(
            "usabc-10hz",
            HppcProtocol(
                c_rates=(1.0, 3.0),
                charge_rate_fraction=0.75,
                soc_step_c_rate=1.0 / 3.0,
                top_charge_soc=0.0,
                initial_rest_s=3600.0,
                sample_s=0.1,
            ),
            3.0,
            "USABC/FreedomCAR style: from the rested full cell, 1C and 3C 10 s discharge "
            "pulses with regen pulses at 75 % of their current, 40 s rests, 10 % steps at "
            "C/3, 1 h relaxation, logged at 10 Hz",
        ),
        HppcVariant(
            "short-rests",
            HppcProtocol(
                pulse_rest_s=20.0,
                initial_rest_s=1200.0,
                relax_s=1200.0,
            ),
            3.0,
            "packtherm's pulses with 20 s rests between them and 20 min relaxations after "
            "each 1C step (and after the logged end of charge), 1 Hz",
        ),
        HppcVariant(
            "fine-steps",
            HppcProtocol(
                c_rates=(0.5, 1.0, 2.0),
                soc_levels=tuple(round(1.0 - 0.05 * k, 2) for k in range(19)),
                pulse_rest_s=30.0,
                soc_step_c_rate=0.5,
                initial_rest_s=1800.0,
                relax_s=1800.0,
                sample_s=2.0,
            ),
            3.0,
            "5 % SOC steps at C/2 with 30 min relaxations, 0.5-2C 10 s pulses with 30 s "
            "rests, logged end of charge, one sample every 2 s",
        ),
        HppcVariant(
            "long-pulses",
            HppcProtocol(
                c_rates=(0.5, 1.0, 2.0, 4.0),
                pulse_s=30.0,
                pulse_rest_s=60.0,
                top_charge_soc=0.0,
                initial_rest_s=1800.0,
                relax_s=5400.0,
            ),
            1.0,
            "from the rested full cell, 0.5-4C 30 s pulses with 60 s rests, 10 % steps at "
            "1C, 90 min relaxations, 1 Hz, in a poorly ventilated chamber (1 W/K)",
        ),
        HppcVariant(
            "coarse-steps",
            HppcProtocol(
                c_rates=(1.0, 2.0, 3.0),
                soc_levels=(1.0, 0.85, 0.7, 0.55, 0.4, 0.25, 0.1),
                soc_step_c_rate=1.0,
            ),
            3.0,
            "15 % SOC steps at 1C (levels 1.0, 0.85, ... 0.1), 1-3C 10 s pulses with 40 s "
            "rests, logged end of charge, 1 h relaxations, 1 Hz",
        ),
        HppcVariant(
            "held-out",
            HppcProtocol(
                c_rates=(0.75, 1.5, 2.5),
                soc_levels=(1.0, 0.92, 0.84, 0.76, 0.68, 0.6, 0.52, 0.44, 0.36, 0.28, 0.2, 0.12),
                pulse_s=15.0,
                pulse_rest_s=45.0,
                soc_step_c_rate=0.75,
                top_charge_soc=0.0,
                initial_rest_s=2400.0,
                relax_s=2400.0,
                sample_s=0.2,
            ),
            5.0,
            "held out of all tuning: from the rested full cell, 0.75-2.5C 15 s pulses with "
            "45 s rests, 8 % steps at 0.75C (levels 1.0, 0.92, ... 0.12), 40 min "
            "relaxations, 5 Hz, chamber 5 W/K",
            held_out=True,
        ),
    )
}


def variant(name: str) -> HppcVariant:
    """The named variant; ValueError listing the names otherwise."""
    try:
        return VARIANTS[name]
    except KeyError:
        raise ValueError(f"unknown HPPC protocol {name!r}; known: {', '.join(VARIANTS)}") from None
