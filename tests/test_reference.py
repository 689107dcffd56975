"""The physics reference cell (PyBaMM DFN) and `packtherm reference`.

Conservation laws and plausibility bands, on short profiles and the committed small data
set under tests/data/reference/ (regenerate with tools/make_test_reference_data.py).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pybamm = pytest.importorskip("pybamm", reason="the 'reference' extra (PyBaMM) is not installed")

from packtherm.drivers.csv_log import read_drive_log, read_hppc_log, write_drive_log  # noqa: E402
from packtherm.models.protocols.hppc import HppcProtocol  # noqa: E402
from packtherm.models.protocols.schedule import segment_edges_s  # noqa: E402
from packtherm.models.reference import dfn as rc  # noqa: E402
from packtherm.models.reference import parameters as params  # noqa: E402
from packtherm.service.cli import main  # noqa: E402

pytestmark = pytest.mark.physics

DATA = Path(__file__).parent / "data" / "reference"
M_C = params.CELL.thermal_mass_j_per_k


def _trapz(y: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def _step_profile() -> tuple[np.ndarray, np.ndarray]:
    """120 s of steps (rest, 3C discharge, 2C charge, 1C), each edge two samples 1 ms apart."""
    levels = [(0.0, 5), (60.0, 30), (0.0, 20), (-40.0, 25), (20.0, 40)]
    t, i, start = [], [], 0.0
    for current, dur in levels:
        seg = np.arange(start, start + dur, 1.0)
        t += [*seg, start + dur - 1e-3]
        i += [current] * (len(seg) + 1)
        start += dur
    t.append(start)
    i.append(levels[-1][0])
    return np.array(t), np.array(i)


@pytest.fixture(scope="module")
def insulated_run() -> rc.ReferenceRun:
    t, i = _step_profile()
    return rc.run_profile(t, i, 25.0, 0.0, initial_soc=0.6)


def test_charge_counted_equals_pybamm_discharge_capacity(insulated_run):
    r = insulated_run
    counted_ah = _trapz(r.current_a, r.time_s) / 3600.0  # exact for a linear profile
    assert r.discharge_ah[-1] == pytest.approx(counted_ah, rel=1e-5, abs=1e-7)
    assert r.soc[-1] == pytest.approx(0.6 - counted_ah / params.CAPACITY_AH, abs=1e-8)


def test_solver_applies_the_requested_current_and_resolves_the_steps(insulated_run):
    r = insulated_run
    t, i = _step_profile()
    np.testing.assert_allclose(r.current_a, i, atol=1e-9)
    # across the 0 -> 60 A edge at 5 s the voltage drops by about I R (R ~ 3 mOhm)
    before, after = np.searchsorted(t, [5.0 - 1e-3, 5.0])
    assert 0.1 < r.voltage_v[before] - r.voltage_v[after] < 0.4


def test_profile_run_matches_a_pybamm_experiment_with_exact_steps():
    """Same 10 s 3C pulse + rest as an Experiment (each step its own integration)."""
    t = np.concatenate([[0.0, 1e-3], np.arange(1.0, 10.0), [10.0 - 1e-3], np.arange(10, 31.0)])
    i = np.where(t < 10.0 - 1e-4, 60.0, 0.0)
    i[0] = 0.0
    prof = rc.run_profile(t, i, 25.0, 0.0, initial_soc=0.5)
    exp = pybamm.Experiment(
        ["Discharge at 60 A for 10 seconds", "Rest for 20 seconds"], period="1 second"
    )
    sim = rc.make_simulation(
        "DFN",
        params.parameter_values(25.0, 0.0),
        experiment=exp,
        solver=pybamm.IDAKLUSolver(rtol=1e-6, atol=1e-6),
    )
    sol = sim.solve(initial_soc=0.5)
    pulse, rest = sol.cycles[0], sol.cycles[1]
    ref_pulse = pulse["Voltage [V]"](np.arange(1.0, 10.0))
    ref_rest = rest["Voltage [V]"](np.arange(11.0, 31.0))
    np.testing.assert_allclose(prof.voltage_v[2:11], ref_pulse, atol=2e-4)
    np.testing.assert_allclose(prof.voltage_v[-20:], ref_rest, atol=2e-4)


def test_insulated_temperature_rise_is_integrated_heat_over_mc(insulated_run):
    r = insulated_run
    rise_k = r.temp_c[-1] - r.temp_c[0]
    assert rise_k > 0.2
    assert rise_k == pytest.approx(_trapz(r.heat_w, r.time_s) / M_C, rel=0.01)


def test_cooling_removes_ha_times_excess_temperature():
    t, i = _step_profile()
    r = rc.run_profile(t, i, 25.0, 2.0, initial_soc=0.6, initial_temp_c=30.0)
    net_j = _trapz(r.heat_w - 2.0 * (r.temp_c - 25.0), r.time_s)
    assert r.temp_c[-1] - r.temp_c[0] == pytest.approx(net_j / M_C, rel=0.01, abs=2e-3)
    assert r.temp_c[-1] < 30.0  # 2 W/K x 5 K outweighs the heat of this profile


def test_sanity_numbers_fall_in_plausible_bands():
    """Bands for a 20 Ah LFP/graphite cell (datasheets, and the paper's Figs. 4-6)."""
    cap_c20, _ = rc.capacity_test_ah(0.05)
    cap_1c, wh_1c = rc.capacity_test_ah(1.0)
    assert 0.99 * 20 <= cap_c20 <= 20.0
    assert 0.95 * 20 <= cap_1c < cap_c20  # graphite diffusivity fixed: not ~84 %
    assert 3.1 < wh_1c / cap_1c < 3.3  # mean discharge voltage of LFP
    r = {
        (temp, c): rc.pulse_resistance_ohm(c * 20.0, temp)[1]
        for temp, c in [(15.0, 1.0), (25.0, 1.0), (45.0, 1.0), (25.0, 0.5), (25.0, 3.0)]
    }
    assert 1e-3 < r[(25.0, 1.0)] < 8e-3
    assert 1.5 < r[(15.0, 1.0)] / r[(45.0, 1.0)] < 4.0  # Arrhenius terms act
    assert r[(25.0, 3.0)] < r[(25.0, 1.0)] < r[(25.0, 0.5)]  # Butler-Volmer
    assert rc.pulse_resistance_ohm(20.0, 25.0, soc=0.1)[1] > 1.3 * r[(25.0, 1.0)]  # paper Fig. 4
    soc = np.linspace(0.05, 1.0, 20)
    dudt = params.entropic_coefficient_v_per_k(soc)
    assert np.all(np.abs(dudt) < 0.6e-3)
    assert dudt.min() < 0 < dudt.max()  # LFP cells change sign across SOC


def test_committed_hppc_file_is_consistent():
    log = read_hppc_log(DATA / "hppc_25c.csv")
    t, i = log["time_s"], log["current_a"]
    proto = HppcProtocol()
    start = 100.0 * proto.start_soc  # before the logged end of the full charge
    assert log["soc_pct"][0] == pytest.approx(start)
    assert np.all(log["ambient_c"] == 25.0)
    counted = (
        start
        - 100.0 * np.concatenate([[0], np.cumsum(0.5 * (i[1:] + i[:-1]) * np.diff(t))]) / 3600 / 20
    )
    np.testing.assert_allclose(log["soc_pct"], counted, atol=2e-3)
    # rested at full charge after the charge's hour of rest: the OCV of SOC 1
    segs = proto.segments(20.0)
    first_pulse = next(k for k, seg in enumerate(segs) if seg.kind == "pulse_discharge")
    rested = np.searchsorted(t, segment_edges_s(segs)[first_pulse] - 1.0)
    assert log["soc_pct"][rested] == pytest.approx(100.0, abs=1e-3)
    assert log["voltage_v"][rested] == pytest.approx(params.VOLTAGE_MAX_V, abs=1e-4)
    assert sorted(set(np.round(np.abs(i[i != 0]), 6))) == [2.0, 10.0, 20.0, 40.0, 60.0]
    size = sum(p.stat().st_size for p in DATA.iterdir())
    assert size < 5e6


@pytest.fixture()
def short_drive(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("PACKTHERM_CACHE_DIR", str(tmp_path / "cache"))
    log = read_drive_log(DATA / "drive_input_160s5p.csv")
    src = tmp_path / "drive.csv"
    write_drive_log(src, {k: v[:61] for k, v in log.items()})
    return src


def test_drive_command_round_trips_columns_and_uses_the_cache(short_drive, tmp_path, capsys):
    out = tmp_path / "ref.csv"
    args = ["reference", "drive", "--from", str(short_drive), "--pack", "160S5P", "--out", str(out)]
    assert main(args) == 0
    src, ref = read_drive_log(short_drive), read_drive_log(out)
    for col in ("time_s", "speed_kmh", "accel_mps2", "accel_pedal_pct", "current_a", "ambient_c"):
        np.testing.assert_array_equal(ref[col], src[col])
    committed = read_drive_log(DATA / "drive_ref_160s5p.csv")
    for col, tol in (("voltage_v", 2e-3), ("soc_pct", 1e-4), ("temp_c", 1e-4)):
        np.testing.assert_allclose(ref[col], committed[col][:61], atol=tol)
    cell_ah = _trapz(src["current_a"] / 5, src["time_s"]) / 3600
    assert ref["soc_pct"][-1] == pytest.approx(80.0 - 100 * cell_ah / 20, abs=1e-3)
    assert 160 * 3.0 < ref["voltage_v"].min() < ref["voltage_v"].max() < 160 * params.VOLTAGE_MAX_V
    capsys.readouterr()
    assert main([*args[:-1], str(tmp_path / "again.csv")]) == 0
    assert "copied from cache" in capsys.readouterr().out
    assert (tmp_path / "again.csv").read_bytes() == out.read_bytes()


@pytest.mark.parametrize(
    ("extra", "expect"),
    [
        (["--pack", "160x5"], "--pack"),
        (["--pack", "160S5P", "--cooling", "-1"], "--cooling"),
        (["--pack", "160S5P", "--out", "/nonexistent/dir/o.csv"], "--out"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(short_drive, tmp_path, capsys, extra, expect):
    args = ["reference", "drive", "--from", str(short_drive), "--out", str(tmp_path / "o.csv")]
    assert main(args + extra) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expect in err


def test_bad_drive_log_names_file_row_and_column(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    text = (DATA / "drive_input_160s5p.csv").read_text().splitlines()
    text[3] = text[3].replace(text[3].split(",")[4], "abc", 1)
    bad.write_text("\n".join(text[:10]) + "\n")
    args = [
        "reference",
        "drive",
        "--from",
        str(bad),
        "--pack",
        "160S5P",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "bad.csv" in err and "row 4" in err and "current_a" in err


def test_bad_ambient_gives_one_line(tmp_path, capsys):
    args = ["reference", "hppc", "--ambient", "200", "--out", str(tmp_path / "h.csv")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--ambient" in err


def test_models_and_cli_import_without_pybamm():
    code = (
        "import sys; sys.modules['pybamm'] = None\n"
        "import packtherm.models.reference.dfn, packtherm.service.cli\n"
        "packtherm.service.cli.build_parser()\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_drive_that_empties_the_cell_gives_one_line(short_drive, tmp_path, capsys):
    log = read_drive_log(short_drive)
    log["soc_pct"] = np.full_like(log["soc_pct"], 1.0)
    empty = tmp_path / "empty.csv"
    write_drive_log(empty, log)
    args = [
        "reference",
        "drive",
        "--from",
        str(empty),
        "--pack",
        "160S5P",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "empty.csv" in err and "stopped at t =" in err


def test_time_varying_ambient_is_followed():
    t = np.arange(0.0, 301.0)
    amb = 25.0 + 10.0 * np.clip(t / 100.0, 0.0, 1.0)
    r = rc.run_profile(t, np.zeros_like(t), amb, 10.0, initial_soc=0.5)
    tau_s = M_C / 10.0
    lag = np.interp(300.0, t, amb) - r.temp_c[-1]
    assert 0.0 < lag < 10.0 * np.exp(-(300.0 - 100.0) / tau_s) + 0.05  # first-order lag
    assert np.all(np.diff(r.temp_c) > -1e-9) and np.all(r.temp_c <= amb + 1e-9)


@pytest.mark.parametrize(("soc", "rel"), [(0.15, 0.15), (0.9, 0.05)])
def test_reversible_heat_is_minus_i_t_docv_dt(soc, rel):
    """PyBaMM's reversible heat uses the entropic coefficient the sanity report prints.

    (At SOC 0.15 the particle surface, which sets the heat, is measurably less lithiated
    than the bulk the rest-state formula uses, where graphite's dU/dT changes fast.)
    """
    pv = params.parameter_values(25.0, 1e3)
    pv["Current function [A]"] = 10.0
    sim = rc.make_simulation(
        "DFN", pv, solver=pybamm.IDAKLUSolver(output_variables=["Reversible heating [W]"])
    )
    sol = sim.solve([0.0, 30.0], initial_soc=soc)
    q_rev_w = float(sol["Reversible heating [W]"](30.0))
    soc_mid = soc - 10.0 * 15.0 / 3600.0 / params.CAPACITY_AH
    expected_w = -10.0 * 298.15 * float(params.entropic_coefficient_v_per_k(np.array([soc_mid]))[0])
    assert abs(expected_w) > 0.1
    assert q_rev_w == pytest.approx(expected_w, rel=rel)
