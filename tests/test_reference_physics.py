"""Parameterisations of the physics cell (`models/reference/physics.py`): each applies its
factors and nothing else, `base` is the reference cell unchanged, and each has its own
cache key while `base` keeps the one its files were cached under."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pybamm", reason="the 'reference' extra (PyBaMM) is not installed")

from packtherm.models.reference import parameters as ref
from packtherm.models.reference.physics import PHYSICS, Physics, physics_named
from packtherm.service.cli import main
from packtherm.service.commands.reference.common import request_key
from packtherm.service.offline.reference_cache import cache_key

pytestmark = pytest.mark.physics  # builds the parameter sets (an eSOH solve each)

T_K = 291.15  # 18 degC: the Arrhenius terms are not 1
KEYS = {
    "graphite_diffusivity": ("Negative particle diffusivity [m2.s-1]", (0.4, T_K)),
    "lfp_diffusivity": ("Positive particle diffusivity [m2.s-1]", (0.4, T_K)),
    "graphite_exchange_current": (
        "Negative electrode exchange-current density [A.m-2]", (1000.0, 12000.0, 30000.0, T_K)
    ),
    "lfp_exchange_current": (
        "Positive electrode exchange-current density [A.m-2]", (1000.0, 8000.0, 22800.0, T_K)
    ),
    "electrolyte_transport": ("Electrolyte conductivity [S.m-1]", (1000.0, T_K)),
    "entropic": ("Positive electrode OCP entropic change [V.K-1]", (0.4,)),
}  # fmt: skip


def _value(pv, name, args) -> float:
    v = pv[name](*args)
    return float(v.evaluate() if hasattr(v, "evaluate") else v)


@pytest.fixture(scope="module")
def base_values():
    return ref.parameter_values(physics="base")


@pytest.mark.parametrize("name", [n for n in PHYSICS if n != "base"])
def test_each_parameterisation_applies_its_factors(base_values, name):
    ph = PHYSICS[name]
    assert ph.reason and not ph.is_base
    pv = ref.parameter_values(physics=name)
    for field, (key, args) in KEYS.items():
        want = getattr(ph, field) * _value(base_values, key, args)
        assert _value(pv, key, args) == pytest.approx(want, rel=1e-12), field
    heat = pv["Cell heat capacity [J.K-1.m-3]"] * ref.CELL.volume_m3
    assert heat == pytest.approx(ref.CELL.thermal_mass_j_per_k * ph.heat_capacity, rel=1e-12)
    assert ref.thermal_mass_j_per_k(name) == pytest.approx(heat, rel=1e-12)
    # the capacity between the OCV limits stays Table 1's: the electrode is rescaled for it
    assert ref._prada_capacity_ah(pv) == pytest.approx(ref.CAPACITY_AH, rel=1e-9)


def test_base_is_the_reference_cell_unchanged(base_values):
    assert PHYSICS["base"].is_base
    assert base_values["Negative particle diffusivity [m2.s-1]"] is ref.graphite_diffusivity
    assert base_values["Positive electrode OCP entropic change [V.K-1]"] is ref.lfp_entropic_v_per_k
    assert base_values["Cell heat capacity [J.K-1.m-3]"] == (
        ref.CELL.thermal_mass_j_per_k / ref.CELL.volume_m3
    )


def test_entropic_coefficient_scales_with_the_parameterisation():
    soc = np.array([0.1, 0.5, 0.9])
    base = ref.entropic_coefficient_v_per_k(soc)
    for name in ("slow-kinetics", "fast-kinetics"):
        got = ref.entropic_coefficient_v_per_k(soc, name)
        assert np.allclose(got, PHYSICS[name].entropic * base, rtol=1e-12, atol=0)


def test_cache_keys_tell_parameterisations_apart_and_base_keeps_its_own():
    fields = {"what": "hppc", "ambient_c": 25.0, "cooling_w_per_k": 3.0}
    before = cache_key({**fields, "model": "DFN", "version": ref.PARAMETER_VERSION, "pybamm": "x"})
    assert request_key(fields, "DFN", "base", "x") == before
    keys = {request_key(fields, "DFN", name, "x") for name in PHYSICS}
    assert len(keys) == len(PHYSICS)


def test_bad_factors_and_names_are_refused(capsys):
    with pytest.raises(ValueError, match="lfp_diffusivity must be > 0"):
        Physics("x", "y", lfp_diffusivity=0.0)
    with pytest.raises(ValueError, match="unknown physics 'nope': one of base"):
        physics_named("nope")
    assert math.isfinite(ref.thermal_mass_j_per_k("lean-electrolyte"))
    with pytest.raises(SystemExit) as exc:
        main(["reference", "drive", "--from", "x.csv", "--pack", "1S1P", "--out", "y.csv",
              "--physics", "nope"])  # fmt: skip
    assert exc.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err
