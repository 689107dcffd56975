"""Low-rate pseudo-OCV tests (`identify --ocv-test`) on data from packtherm's own TECM."""

from __future__ import annotations

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import write_hppc_log
from packtherm.models.cell.params import CellParameters
from packtherm.models.identification.identify import IdentificationError, identify_cell
from packtherm.models.identification.ocv import sweep_ocv
from packtherm.models.protocols.hppc_log import HppcLog
from packtherm.models.protocols.low_rate_ocv import OcvTestProtocol
from packtherm.models.protocols.synth import synthesize_hppc, synthesize_log
from packtherm.service.cli import main

pytestmark = pytest.mark.slow

THERMOSTAT_W_PER_K = 1e5


@pytest.fixture(scope="module")
def cell() -> CellParameters:
    return load_cell_parameters(bundled("cells/lfp-20ah-representative.yaml"))


def synthesize_ocv_test(cell: CellParameters, ambient_c: float) -> dict[str, np.ndarray]:
    """The C/20 OCV test of `cell` through the TECM (linear hold), sampled every 60 s."""
    segments = OcvTestProtocol().segments(cell.capacity_ah)
    return synthesize_log(cell, segments, ambient_c, 1.0, THERMOSTAT_W_PER_K, dt_s=60.0)


@pytest.fixture(scope="module")
def ocv_test_25c(cell) -> dict[str, np.ndarray]:
    return synthesize_ocv_test(cell, 25.0)


def test_sweep_mean_is_the_ocv(cell, ocv_test_25c):
    d = ocv_test_25c
    soc, ocv, half_gap = sweep_ocv(d["time_s"], d["current_a"], d["voltage_v"], d["soc_pct"] / 100)
    assert soc[0] == pytest.approx(0.03) and soc[-1] == pytest.approx(0.98)
    truth = cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    assert np.max(np.abs(ocv - truth)) < 1e-3
    # half the gap is the C/20 overpotential: positive, a few mV at 1 A
    assert 0 < np.median(half_gap) < 0.01


def test_identify_uses_the_ocv_test(cell, hppc_25c, ocv_test_25c):
    hppc = HppcLog.from_table("hppc_25c.csv", hppc_25c)
    test = HppcLog.from_table("ocv_25c.csv", ocv_test_25c)
    found = identify_cell([hppc], cell, ocv_tests=[test])
    soc = np.round(np.arange(0.1, 0.98, 0.01), 6)
    got = found.cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    want = cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    assert np.max(np.abs(got - want)) < 1e-3
    rep = found.report["ocv"]["ocv_tests"]["25.0"]
    assert rep["file"] == "ocv_25c.csv" and rep["vs_rested_points"] >= 8
    assert abs(rep["vs_rested_mean_v"]) < 1e-3 and rep["vs_rested_max_abs_v"] < 2e-3
    # without the OCV test the SOC-step fill sets the OCV between the rested points; on
    # TECM-made data it is exact too (the overpotential it removes is the TECM's own), so
    # the test's gain shows only on the physics cell (bench/bench_accuracy.py --ocv-test)
    plain_cell = identify_cell([hppc], cell, soc_lag_25c_s=0.0).cell  # TECM: no surface lag
    plain = plain_cell.ocv_at_many(soc, np.full_like(soc, 25.0))
    assert np.max(np.abs(plain - want)) < 1e-3
    # the sweep, not the fill, set this OCV: the table holds the sweep's mean voltage at
    # each of its SOC points (to the file's 1 uV rounding), which the fill does not
    s_sw, ocv_sw, _ = sweep_ocv(test.time_s, test.current_a, test.voltage_v, test.soc_pct / 100)
    inside = (s_sw > 0.1 + 1e-9) & (s_sw < 0.9 - 1e-9)  # between the rested levels
    on_table = found.cell.ocv_at_many(s_sw[inside], np.full(inside.sum(), 25.0))
    assert np.max(np.abs(on_table - ocv_sw[inside])) < 1e-6
    without = plain_cell.ocv_at_many(s_sw[inside], np.full(inside.sum(), 25.0))
    assert np.max(np.abs(without - ocv_sw[inside])) > 1e-5


def _cli_error(tmp_path, capsys, table, name="bad.csv") -> str:
    hppc = tmp_path / "hppc.csv"
    write_hppc_log(hppc, table["hppc"])
    bad = tmp_path / name
    write_hppc_log(bad, table["ocv"])
    code = main(["identify", str(hppc), "--ocv-test", str(bad), "--out", str(tmp_path / "c.yaml")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and str(bad) in err
    return err


@pytest.fixture(scope="module")
def hppc_25c(cell) -> dict[str, np.ndarray]:
    return synthesize_hppc(cell, 25.0, None, THERMOSTAT_W_PER_K)


def test_broken_ocv_tests_give_one_clear_error(tmp_path, capsys, cell, hppc_25c, ocv_test_25c):
    d = ocv_test_25c
    no_charge = {k: v[d["current_a"] >= 0] for k, v in d.items()}
    err = _cli_error(tmp_path, capsys, {"hppc": hppc_25c, "ocv": no_charge})
    assert "no charge part" in err
    backwards = {k: v.copy() for k, v in d.items()}
    backwards["time_s"][100] = backwards["time_s"][98]
    err = _cli_error(tmp_path, capsys, {"hppc": hppc_25c, "ocv": backwards})
    assert "row 102, column time_s" in err  # data row 100 is the file's row 102
    # the same check in the numerics, for logs that do not come from a CSV reader
    with pytest.raises(IdentificationError, match=r"^x\.csv: OCV test: row 102, column time_s"):
        identify_cell(
            [HppcLog.from_table("h.csv", hppc_25c)],
            cell,
            ocv_tests=[HppcLog.from_table("x.csv", backwards)],
        )
    elsewhere = dict(d, ambient_c=np.full(len(d["time_s"]), 35.0))
    err = _cli_error(tmp_path, capsys, {"hppc": hppc_25c, "ocv": elsewhere})
    assert "35 degC" in err and "25 degC" in err
