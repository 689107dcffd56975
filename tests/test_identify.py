"""Identification round trips on HPPC logs made by packtherm's own TECM, and bad-data errors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import write_hppc_log
from packtherm.models.cell.params import CellParameters
from packtherm.models.identification.identify import IdentificationError, identify_cell
from packtherm.models.protocols.hppc import HppcProtocol
from packtherm.models.protocols.hppc_log import HppcLog
from packtherm.models.protocols.synth import synthesize_hppc
from packtherm.service.cli import main

THERMOSTAT_W_PER_K = 1e5  # holds the cell at the chamber temperature
NAMES = ("R0", "R1", "R2", "C1", "C2")


@pytest.fixture(scope="module")
def default_cell() -> CellParameters:
    return load_cell_parameters(bundled("cells/lfp-20ah-representative.yaml"))


def table_cell(base: CellParameters) -> CellParameters:
    """A table-mode truth with irregular values (seeded): R0, R1, C1 scaled by a random
    factor per T x |I| node, R2 and C2 per T (the slow branch's current dependence is not
    identifiable from 10 s pulses, see identification.level_fit); the SOC shape is the default's."""
    rng = np.random.default_rng(7)
    t = {k: np.array(v, dtype=float) for k, v in base.tables.items()}
    for k in ("r0_ohm", "r1_ohm", "c1_f"):
        t[k] = t[k] * rng.uniform(0.9, 1.1, (1, *t[k].shape[1:]))
    slow = rng.uniform(0.9, 1.1, (1, t["r2_ohm"].shape[1], 1))
    t["r2_ohm"] = np.repeat(t["r2_ohm"][:, :, :1] * slow, t["r2_ohm"].shape[2], axis=2)
    t["c2_f"] = np.repeat(t["c2_f"][:, :, :1] / slow**0.5, t["c2_f"].shape[2], axis=2)
    return dataclasses.replace(base, current_dependence="table", tables=t, butler_volmer={})


LEVELS = np.arange(1, 11) / 10  # the default protocol's SOC levels


def relative_errors(found: CellParameters, truth: CellParameters, r2_at_rest: bool, soc=None):
    """Max |relative error| per parameter over the identified levels (SOC levels x tested T x
    |I|; the nodes between them follow a PCHIP in SOC and Arrhenius in T, see soc_nodes and
    arrhenius_nodes, where the TECM-made truth interpolates linearly)."""
    soc = LEVELS if soc is None else soc
    temps = found.metadata["identification"]["temperatures_c"]
    s, t, i = np.meshgrid(soc, temps, found.current_axis_a, indexing="ij")
    s, t, i = s.ravel(), t.ravel(), i.ravel()
    got, _ = found.rc_at_many(s, t, i)
    want, _ = truth.rc_at_many(s, t, i)
    if r2_at_rest:  # the relaxation's R2: the truth at zero current
        want[:, 2] = truth.rc_at_many(s, t, np.zeros_like(i))[0][:, 2]
    return dict(zip(NAMES, np.max(np.abs(got / want - 1.0), axis=0), strict=True))


def identify_synthetic(truth: CellParameters, temps, mode: str, cooling=THERMOSTAT_W_PER_K):
    logs = [
        HppcLog.from_table(f"{temp:g}C", synthesize_hppc(truth, temp, None, cooling))
        for temp in temps
    ]
    # TECM-made logs: the TECM's SOC is its own surface SOC, no lag to correct for
    return identify_cell(logs, truth, mode, soc_lag_25c_s=0.0)


@pytest.mark.slow
def test_round_trip_table_mode(default_cell):
    truth = table_cell(default_cell)
    result = identify_synthetic(truth, (25.0, 35.0), "table")
    err = relative_errors(result.cell, truth, r2_at_rest=False)
    assert result.report["summary"]["pulses_failed"] == 0
    assert result.report["summary"]["min_r_squared"] > 0.9999
    axis = result.cell.soc_axis  # the protocol's levels, and nodes 0.05 apart between them
    assert np.allclose(axis, np.arange(2, 21) / 20) and set(LEVELS) <= set(axis.tolist())
    assert err["R0"] < 0.02 and err["R1"] < 0.02 and err["R2"] < 0.02, err
    assert err["C1"] < 0.10 and err["C2"] < 0.10, err
    # rested OCV back exactly, dOCV/dT from the two temperatures
    for s in LEVELS:
        for temp in (25.0, 35.0):
            assert abs(result.cell.ocv_at(s, temp) - truth.ocv_at(s, temp)) < 2e-5
    soc = LEVELS[1:-1]
    assert np.allclose(result.cell.docv_dt_at_many(soc), truth.docv_dt_at_many(soc), atol=5e-6)


@pytest.mark.slow
def test_round_trip_butler_volmer_default_set(default_cell):
    # a chamber, not an ideal thermostat: hA 5 W/K, the cell warms by up to ~0.8 K
    result = identify_synthetic(default_cell, (15.0, 35.0), "butler_volmer", cooling=5.0)
    found = result.cell
    assert found.current_dependence == "butler_volmer"
    # R2 is compared with the truth's R2 at rest (relaxation), see identification.level_fit
    soc = LEVELS
    err = relative_errors(found, default_cell, r2_at_rest=True)
    assert err["R0"] < 0.02 and err["R1"] < 0.02 and err["R2"] < 0.02, err
    assert err["C1"] < 0.10 and err["C2"] < 0.10, err
    # dOCV/dT from the rested points at the two temperatures
    got, want = found.docv_dt_at_many(soc), default_cell.docv_dt_at_many(soc)
    assert np.allclose(got, want, atol=2e-6), (got, want)
    # Butler-Volmer extrapolates beyond the largest pulse: R0 keeps falling, stays positive
    r_big = found.rc_at(0.5, 25.0, 150.0)[0][0]
    assert 0 < r_big < found.rc_at(0.5, 25.0, 60.0)[0][0]
    # OCV: rested points exact, the steep ends filled from the SOC steps within 6 mV
    worst = max(
        abs(found.ocv_at(s, temp) - default_cell.ocv_at(s, temp))
        for s in found.ocv_soc_axis
        for temp in (15.0, 35.0)
    )
    assert worst < 6e-3
    assert len(found.ocv_soc_axis) > len(LEVELS) + 10  # the ends were filled


@pytest.mark.slow
def test_failed_pulse_is_reported_and_filled(default_cell):
    data = synthesize_hppc(default_cell, 25.0, None, THERMOSTAT_W_PER_K)
    # corrupt both 3C pulses of the level at SOC 0.6: a 20 mV oscillation no 2-RC model
    # can follow, so the 60 A node there has no usable pulse left
    soc, cur = data["soc_pct"], data["current_a"]
    for sign in (1.0, -1.0):
        k = np.nonzero((np.abs(cur - sign * 60.0) < 1e-9) & (soc < 61) & (soc > 55))[0]
        data["voltage_v"][k[1] : k[-1]] += 0.02 * np.sin(np.arange(k[-1] - k[1]))
    result = identify_cell([HppcLog.from_table("bad.csv", data)], default_cell)
    failed = [p for p in result.report["pulses"] if p["status"] != "ok"]
    assert all(p["problems"] for p in failed)
    assert {(p["current_a"], round(p["soc"], 1)) for p in failed} >= {(60.0, 0.6), (-60.0, 0.6)}
    assert result.report["summary"]["pulses_failed"] == len(failed)
    filled = result.report["filled_nodes"]
    assert any(n["current_a"] == 60.0 and abs(n["soc"] - 0.6) < 0.01 for n in filled)
    r1 = result.cell.rc_at(0.6, 25.0, 60.0)[0][1]  # interpolated between its neighbours
    assert abs(r1 / default_cell.rc_at(0.6, 25.0, 60.0)[0][1] - 1) < 0.05


# ------------------------------------------------------------------ bad data via the CLI


def _hppc(tmp_path, cell):
    data = synthesize_hppc(cell, 25.0, None, THERMOSTAT_W_PER_K)
    path = tmp_path / "h.csv"
    write_hppc_log(path, data)
    return path, data


def _run_cli(args, capsys):
    code = main(args)
    return code, capsys.readouterr().err


def test_bad_data_errors_name_file_row_column(tmp_path, capsys, default_cell):
    path, _ = _hppc(tmp_path, default_cell)
    lines = path.read_text().splitlines()
    out = str(tmp_path / "c.yaml")

    bad = tmp_path / "nan.csv"
    row = lines[5].split(",")
    row[2] = "nan"
    bad.write_text("\n".join([*lines[:5], ",".join(row), *lines[6:]]) + "\n")
    code, err = _run_cli(["identify", str(bad), "--out", out], capsys)
    assert code == 2 and "nan.csv" in err and "row 6" in err and "voltage_v" in err

    bad = tmp_path / "time.csv"
    bad.write_text("\n".join([lines[0], lines[3], lines[2], *lines[4:]]) + "\n")
    code, err = _run_cli(["identify", str(bad), "--out", out], capsys)
    assert code == 2 and "time.csv" in err and "time_s" in err and "row 3" in err

    bad = tmp_path / "cols.csv"
    bad.write_text("\n".join(",".join(x.split(",")[:4]) for x in lines[:50]) + "\n")
    code, err = _run_cli(["identify", str(bad), "--out", out], capsys)
    assert code == 2 and "cols.csv" in err and "ambient_c" in err


def test_no_rests_and_no_pulses(default_cell):
    n = 500
    t = np.arange(n, dtype=float)
    base = dict(time_s=t, voltage_v=np.full(n, 3.3), temp_c=np.full(n, 25.0),
                ambient_c=np.full(n, 25.0), soc_pct=np.linspace(90, 80, n))  # fmt: skip
    with pytest.raises(IdentificationError, match=r"x\.csv: column current_a: no rests"):
        identify_cell([HppcLog.from_table("x.csv", {**base, "current_a": np.full(n, 20.0)})],
                      default_cell)  # fmt: skip
    with pytest.raises(IdentificationError, match=r"y\.csv: column current_a: no pulses"):
        identify_cell([HppcLog.from_table("y.csv", {**base, "current_a": np.zeros(n)})],
                      default_cell)  # fmt: skip
    load_then_rest = np.where(t < 300, 20.0, 0.0)
    with pytest.raises(IdentificationError, match="no pulses"):
        identify_cell([HppcLog.from_table("z.csv", {**base, "current_a": load_then_rest})],
                      default_cell)  # fmt: skip


@pytest.mark.slow
def test_cli_writes_cell_report_and_plots(tmp_path, capsys, default_cell):
    path, _ = _hppc(tmp_path, default_cell)
    out = tmp_path / "cell.yaml"
    code = main(["identify", str(path), "--out", str(out), "--report", str(tmp_path / "rep")])
    assert code == 0, capsys.readouterr().err
    cell = load_cell_parameters(out)
    assert cell.metadata["provenance"]["data"][0]["file"] == str(path)
    assert "packtherm identify" in cell.metadata["provenance"]["command"]
    for name in ("report.json", "r0_vs_soc.png", "r2_vs_soc.png", "c2_vs_soc.png", "ocv.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 1000
    # every level reports its slow branch, each from its own relaxation
    levels = json.loads((tmp_path / "rep" / "report.json").read_text())["levels"]
    assert all(lv["r2_rest_ohm"] > 0 and lv["tau2_rest_s"] > 0 for lv in levels)
    assert not any(lv["problems"] for lv in levels)


def test_log_without_end_of_charge_borrows_the_top_slow_branch(default_cell):
    # a lab log that opens with the rested full cell: nothing relaxes before the first
    # pulses, so SOC 1.0 takes its slow branch from the level below, and says so
    proto = HppcProtocol(soc_levels=(1.0, 0.9, 0.8), top_charge_soc=0.0)
    data = synthesize_hppc(default_cell, 25.0, proto, THERMOSTAT_W_PER_K)
    levels = identify_cell([HppcLog.from_table("h", data)], default_cell).report["levels"]
    assert [round(lv["soc"], 3) for lv in levels] == [1.0, 0.9, 0.8]
    assert "tau2 and R2 taken from the level at SOC 0.900" in levels[0]["problems"][0]
    assert levels[0]["tau2_rest_s"] == pytest.approx(levels[1]["tau2_rest_s"], rel=1e-6)
    assert not levels[1]["problems"] and not levels[2]["problems"]


REFERENCE = Path(__file__).parent / "data" / "reference"


@pytest.mark.slow
def test_against_physics_reference(tmp_path):
    """Identify from the PyBaMM reference HPPC (25 C, insulated), validate on its 4C drive."""
    cell = tmp_path / "ref.yaml"
    assert main(["identify", str(REFERENCE / "hppc_25c.csv"), "--out", str(cell)]) == 0
    drive = REFERENCE / "drive_ref_160s5p.csv"
    args = ["validate", str(drive), "--pack", "160S5P", "--out"]
    assert main([*args, str(tmp_path / "v"), "--cell", str(cell)]) == 0
    literature = bundled("cells/lfp-20ah-representative.yaml")
    assert main([*args, str(tmp_path / "d"), "--cell", str(literature)]) == 0
    got = json.loads((tmp_path / "v" / "report.json").read_text())["overall"]
    default = json.loads((tmp_path / "d" / "report.json").read_text())["overall"]
    # measured: MAE 2.3 mV, RMSE 2.8 mV (the literature set: 14 mV MAE). One temperature
    # gives no temperature dependence, and this drive warms the cell by 2.4 K; the
    # targets are checked with four temperatures in test_accuracy_physics.py
    assert got["voltage_mae_v"] < 3e-3 and got["voltage_rmse_v"] < 4e-3
    assert got["voltage_mae_v"] < 0.5 * default["voltage_mae_v"]
    assert got["temp_max_abs_k"] < max(0.3, 0.05 * got["temp_rise_k"])
